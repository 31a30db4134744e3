#include "support/view.h"

#include "support/cli.h"

namespace sd::tools {

void add_view_options(CLI::App& app, ViewOptions& v) {
  app.add_option("--width", v.width, "orbit image width")->check(CLI::Range(1, 65536));
  app.add_option("--height", v.height, "orbit image height")->check(CLI::Range(1, 65536));
  app.add_option("--fov", v.fov, "orbit horizontal field of view in degrees")->check(CLI::Range(1.0, 170.0));
  app.add_option("--elevation", v.elevation, "orbit elevation in degrees")->check(CLI::Range(-89.0, 89.0));
  app.add_option("--up", v.up, "orbit world up axis: x, y, z, -x, -y, -z (INRIA/COLMAP scenes are often -y)");
}

OrbitOptions orbit_options(const ViewOptions& v, int count) {
  OrbitOptions o;
  o.count = count;
  o.width = v.width;
  o.height = v.height;
  o.fov_x_deg = v.fov;
  o.elevation_deg = v.elevation;
  o.up = parse_axis(v.up);
  return o;
}

void add_threads_option(CLI::App& app, int& threads) {
  app.add_option("--threads", threads, "worker threads (0: all)")->check(CLI::Range(0, 1024));
}

ThreadLimit::ThreadLimit(int threads) {
  if (threads > 0)
    control_ = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
}
ThreadLimit::~ThreadLimit() = default;

}  // namespace sd::tools
