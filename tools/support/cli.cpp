#include "support/cli.h"

#include <sd/core/error.h>
#include <sd/core/file.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <new>
#include <sstream>

#include "support/failed_allocation.h"

namespace {
std::vector<std::string>& activities() {
  static std::vector<std::string> a;
  return a;
}
// The innermost activity an exception unwound through (set as its Activity is destroyed).
std::string& failed_activity() {
  static std::string a;
  return a;
}
// "out of memory[ while <the activity that failed>] (<detail>)".
std::string out_of_memory(const std::string& detail) {
  std::string msg = "out of memory";
  if (!failed_activity().empty()) msg += " while " + failed_activity();
  return msg + " (" + detail + ")";
}
}  // namespace

namespace sd::tools {

CLI::Validator positive_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (text.empty() || *end != '\0' || !std::isfinite(v) || v <= 0)
          return "must be a positive number, not " + text;
        return {};
      },
      "POSITIVE");
}

Activity::Activity(std::string what) : uncaught_(std::uncaught_exceptions()) {
  // An exception that unwound through an earlier activity and was handled is history now.
  if (uncaught_ == 0) failed_activity().clear();
  activities().push_back(std::move(what));
}
Activity::~Activity() {
  if (std::uncaught_exceptions() > uncaught_ && failed_activity().empty()) failed_activity() = activities().back();
  activities().pop_back();
}

namespace {
// CLI::Range lets NaN through (every comparison with it is false) and infinities through open
// ranges: every floating-point option must hold finite numbers.
void check_finite_options(const CLI::App& app) {
  for (const CLI::Option* opt : app.get_options()) {
    if (opt->get_type_name().find("FLOAT") == std::string::npos) continue;
    for (const std::string& text : opt->results()) {
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (end != text.c_str() && !std::isfinite(v))
        throw CLI::ValidationError(opt->get_name(), "must be a finite number, not " + text);
    }
  }
  for (const CLI::App* sub : app.get_subcommands()) check_finite_options(*sub);
}
}  // namespace

int run_tool(const char* tool, int argc, char** argv, CLI::App& app, const std::function<int()>& body) {
  failed_activity().clear();
  try {
    app.parse(argc, argv);
    check_finite_options(app);
  } catch (const CLI::ParseError& e) {
    // --help and --version print what they print; an argument error is one line with the tool's
    // name, like every other error (CLI11 writes two, without it).
    if (e.get_exit_code() == 0) return app.exit(e);
    std::string what = e.what();
    for (char& c : what)
      if (c == '\n') c = ' ';
    std::fprintf(stderr, "%s: error: %s (see %s --help)\n", tool, what.c_str(), tool);
    return 2;
  }
  try {
    return body();
  } catch (const std::bad_alloc&) {
    // (The Activity objects are gone by now; the innermost one unwound through was recorded.)
    const std::size_t n = failed_allocation_bytes();
    const std::string msg = out_of_memory(n ? "a " + byte_size(double(n)) + " allocation failed"
                                            : "the input or the options need more memory than is available");
    std::fprintf(stderr, "%s: error: %s\n", tool, msg.c_str());
    return 1;
  } catch (const std::length_error&) {
    std::fprintf(stderr, "%s: error: %s\n", tool,
                 out_of_memory("an array larger than can be allocated was asked for").c_str());
    return 1;
  } catch (const std::filesystem::filesystem_error& e) {
    std::string msg = e.path1().string() + ": " + e.code().message();
    if (!e.path2().empty()) msg += " (" + e.path2().string() + ")";
    std::fprintf(stderr, "%s: error: %s\n", tool, msg.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::string what = json_message(e);
    for (char& c : what)
      if (c == '\n') c = ' ';
    std::fprintf(stderr, "%s: error: %s\n", tool, what.c_str());
    return 1;
  }
}

std::array<float, 3> parse_rgb(const std::string& text) {
  if (text == "white") return {1.0f, 1.0f, 1.0f};
  if (text == "black") return {0.0f, 0.0f, 0.0f};
  std::array<float, 3> c{};
  std::stringstream ss(text);
  std::string part;
  int k = 0;
  while (std::getline(ss, part, ',')) {
    if (k >= 3) throw InvalidInput("colour '" + text + "': expected r,g,b");
    try {
      std::size_t used = 0;
      c[k] = std::stof(part, &used);
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw InvalidInput("colour '" + text + "': '" + part + "' is not a number");
    }
    if (!(c[k] >= 0.0f && c[k] <= 1.0f)) throw InvalidInput("colour '" + text + "': components must be in [0,1]");
    ++k;
  }
  if (k != 3) throw InvalidInput("colour '" + text + "': expected r,g,b");
  return c;
}

std::array<double, 6> parse_box(const std::string& text, const std::string& flag) {
  const std::string shape = flag + " must be six numbers x0,y0,z0,x1,y1,z1, not '" + text + "'";
  std::vector<double> v;
  try {
    v = parse_numbers(text, flag);
  } catch (const InvalidInput&) {
    throw InvalidInput(shape);
  }
  if (v.size() != 6 || text.back() == ',') throw InvalidInput(shape);
  for (int k = 0; k < 3; ++k)
    if (!(v[static_cast<std::size_t>(k + 3)] > v[static_cast<std::size_t>(k)]))
      throw InvalidInput(flag + ": the upper corner must exceed the lower on every axis ('" + text + "')");
  return {v[0], v[1], v[2], v[3], v[4], v[5]};
}

Eigen::Vector3d parse_vec3(const std::string& text, const std::string& flag, bool allow_scalar) {
  if (text == "x" || text == "y" || text == "z" || text == "-x" || text == "-y" || text == "-z")
    return parse_axis(text, flag);
  const std::vector<double> v = parse_numbers(text, flag + " '" + text + "'");
  if (allow_scalar && v.size() == 1) return Eigen::Vector3d::Constant(v[0]);
  if (v.size() != 3)
    throw InvalidInput(flag + " '" + text + "': expected x,y,z" + (allow_scalar ? " or one number" : ""));
  return {v[0], v[1], v[2]};
}

void add_splat_proxy_options(CLI::App& app, SplatProxyOptions& o, const std::string& context) {
  const std::string c = context + ": ";
  app.add_option("--splat-k", o.k, c + "radius of each Gaussian's ellipsoid in standard deviations")
      ->check(CLI::Range(0.1, 10.0));
  app.add_option("--splat-opacity", o.min_opacity, c + "ignore Gaussians below this opacity")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--splat-resolution", o.resolution, c + "proxy grid steps along the longest side of the robust box")
      ->check(CLI::Range(8, 1024));
  app.add_option(
         "--splat-budget", o.max_vertices,
         c + "at most about this many proxy vertices for the collapse: beyond it the proxy surface is meshed on a "
             "grid coarsened by the smallest factor that fits, around the same fine union (default: 40 x "
             "vertices, at least 15000; 0: none)")
      ->check(CLI::Range(0L, 1000000000L));
  app.add_option("--splat-coarsen", o.coarsen,
                 c + "mesh the proxy surface on the grid coarsened by this factor instead of by --splat-budget "
                     "(1: the fine grid)")
      ->check(CLI::Range(1, 8));
  app.add_option("--splat-offset", o.offset, c + "grow the ellipsoid union by this (relative to the robust diagonal)")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--splat-min-component", o.min_component_fraction,
                 c + "drop proxy components holding less than this fraction of the centres")
      ->check(CLI::Range(0.0, 0.99));
  app.add_option("--splat-closing", o.closing,
                 c + "fill gaps and tunnels narrower than about twice this (relative to the robust diagonal; "
                     "default: 0.3/sqrt(vertices); 0: none)")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--splat-fringe", o.fringe_size,
                 c + "leave out Gaussians this many times larger than the median and fainter than 0.5 (0: keep them)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--splat-density", o.min_density,
                 c + "leave out Gaussians whose neighbourhood holds less than this fraction of the median opacity mass "
                     "(floaters; 0: keep them)")
      ->check(CLI::Range(0.0, 1.0));
}

std::pair<int, int> parse_frame_range(const std::string& range, int frames) {
  if (range.empty()) return {0, frames};
  const auto colon = range.find(':');
  auto number = [&](const std::string& s) {
    std::size_t used = 0;
    int v = -1;
    try {
      v = std::stoi(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (s.empty() || used != s.size() || v < 0)
      throw InvalidInput("--frame-range " + range + ": expected A:B, frame numbers from 0");
    return v;
  };
  if (colon == std::string::npos) throw InvalidInput("--frame-range " + range + ": expected A:B (frames A to B-1)");
  const int a = number(range.substr(0, colon)), b = number(range.substr(colon + 1));
  if (a >= b) throw InvalidInput("--frame-range " + range + ": empty (A:B renders frames A to B-1)");
  if (b > frames)
    throw InvalidInput("--frame-range " + range + ": the animation has " + std::to_string(frames) + " frames (0 to " +
                       std::to_string(frames - 1) + ")");
  return {a, b};
}

}  // namespace sd::tools
