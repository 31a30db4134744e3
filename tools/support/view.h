#pragma once
// The orbit view options (--width --height --fov --elevation --up) and --threads, declared once
// in every tool that renders.
#include <sd/splat/camera.h>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

namespace sd::tools {

/// Orbit framing given on the command line. Defaults are the tool's: set them before add_view_options.
struct ViewOptions {
  int width = 512, height = 512;
  double fov = 50.0, elevation = 20.0;  ///< degrees
  std::string up = "y";                 ///< x, y, z, -x, -y, -z
};

/// Declares --width, --height, --fov, --elevation and --up (with the same ranges in every tool).
void add_view_options(CLI::App& app, ViewOptions& view);

/// OrbitOptions for `count` views of `view` (the up axis parsed; throws InvalidInput naming --up).
OrbitOptions orbit_options(const ViewOptions& view, int count);

/// Declares --threads (0: all).
void add_threads_option(CLI::App& app, int& threads);

/// Limits TBB's worker threads to `threads` while alive (no limit for 0).
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads);
  ~ThreadLimit();

 private:
  std::unique_ptr<tbb::global_control> control_;
};

}  // namespace sd::tools
