#pragma once
// Shared command-line helpers for the tools: exception → one-line error and exit code,
// colour parsing, JSON reports.
#include <sd/core/file.h>
#include <sd/core/parse.h>
#include <sd/splat/camera.h>
#include <sd/splat/splat_proxy.h>

#include <CLI/CLI.hpp>
#include <array>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace sd::tools {

/// Runs `body`, turning sd::Error and std::exception into "tool: error: message" on stderr and
/// exit code 1 (2 for command-line errors). Returns the exit code. Out of memory reads "out of
/// memory while <the innermost Activity> (a <size> allocation failed)"; std::filesystem errors
/// name their path and reason.
int run_tool(const char* tool, int argc, char** argv, CLI::App& app, const std::function<int()>& body);

/// What the tool is doing ("rendering 120 frames of 1920x1080"), for the message of a failed
/// allocation; nested, innermost wins. On the main thread only.
class Activity {
 public:
  explicit Activity(std::string what);
  ~Activity();
  Activity(const Activity&) = delete;
  Activity& operator=(const Activity&) = delete;

 private:
  int uncaught_;  // exceptions in flight when made: more at destruction means unwinding through it
};

/// Runs `f` as an Activity: `tools::doing("reading " + path, [&] { return read_mesh(path); })`.
template <class F>
decltype(auto) doing(std::string what, F&& f) {
  const Activity a(std::move(what));
  return f();
}

/// A check for options that take a positive finite number (CLI::PositiveNumber prints a range up
/// to DBL_MAX, 309 digits, in its message).
CLI::Validator positive_number();

/// Parses "r,g,b" (floats in [0,1]) or the names white/black. Throws sd::InvalidInput.
std::array<float, 3> parse_rgb(const std::string& text);

/// An axis name x, y, z, -x, -y, -z (sd/core/parse.h).
using sd::parse_axis;

/// Comma-separated finite numbers (sd/core/parse.h).
using sd::parse_numbers;

/// Parses a box "x0,y0,z0,x1,y1,z1" (lower corner, upper corner). Throws sd::InvalidInput naming
/// `flag` unless it is six finite numbers with the upper corner above the lower on every axis.
std::array<double, 6> parse_box(const std::string& text, const std::string& flag);

/// Parses "a,b,c" (or an axis name as parse_axis; or, when `allow_scalar`, one number s as s,s,s).
/// Throws sd::InvalidInput naming `flag`.
Eigen::Vector3d parse_vec3(const std::string& text, const std::string& flag, bool allow_scalar = false);

/// Writes a JSON report atomically (pretty-printed). Text that is not UTF-8 (a file name with a
/// 0xFF byte) is written with U+FFFD in its place: a report never fails after the outputs it
/// describes were written. Inline: the tools that read JSON build with nlohmann's diagnostics,
/// whose json is another type (sd_json_reader in cmake/).
inline void write_report(const std::filesystem::path& path, const nlohmann::json& report) {
  write_file_atomic(path, report.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
}

/// The --splat-* options of the splat proxy (splat_proxy.h), the same in every tool that builds
/// one; `context` starts each help line ("3DGS input", "--auto-cage").
void add_splat_proxy_options(CLI::App& app, SplatProxyOptions& o, const std::string& context);

/// `--frame-range A:B`: frames A … B − 1 of `frames` ("" is all of them). Throws InvalidInput.
std::pair<int, int> parse_frame_range(const std::string& range, int frames);

}  // namespace sd::tools
