#include "fixtures.h"

#include <sd/core/mesh/implicit.h>
#include <sd/core/rng.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace sd::test {
namespace fs = std::filesystem;

Gaussians random_scene(const RandomSceneOptions& o) {
  Gaussians g;
  g.resize(o.count, o.sh_degree);
  Rng rng(o.seed);
  for (long i = 0; i < o.count; ++i) {
    const bool near = rng.uniform() < o.near_fraction;
    const double z = near ? rng.uniform(0.05, 0.5) : rng.uniform(o.depth_lo, o.depth_hi);
    g.means.row(i) << static_cast<float>(rng.uniform(-o.spread, o.spread) * z),
        static_cast<float>(rng.uniform(-o.spread, o.spread) * z), static_cast<float>(z);
    Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    const double scale = rng.uniform(0.3, 3.0);  // unnormalized, as trained scenes store them
    g.rotations.row(i) << static_cast<float>(scale * q.w()), static_cast<float>(scale * q.x()),
        static_cast<float>(scale * q.y()), static_cast<float>(scale * q.z());
    for (int a = 0; a < 3; ++a)
      g.log_scales(i, a) = static_cast<float>(o.log_scale_mean + o.log_scale_sd * rng.normal());
    g.opacity_logits(i) = static_cast<float>(rng.uniform(-3.0, 4.0));
    for (int k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>((k < 3 ? 1.2 : 0.3) * rng.normal());
  }
  if (o.extras) {
    ExtraProperty a{"nx", PlyType::Float32, {}}, b{"label", PlyType::UInt8, {}}, c{"weight", PlyType::Float64, {}},
        d{"id", PlyType::Int32, {}}, e{"tag", PlyType::Int16, {}}, f{"count", PlyType::UInt32, {}};
    for (long i = 0; i < o.count; ++i) {
      a.values.push_back(static_cast<float>(rng.normal()));
      b.values.push_back(static_cast<double>(rng.next() % 256));
      c.values.push_back(rng.normal() * 1e-3);
      d.values.push_back(static_cast<double>(static_cast<std::int32_t>(rng.next())));
      e.values.push_back(static_cast<double>(static_cast<std::int16_t>(rng.next())));
      f.values.push_back(static_cast<double>(static_cast<std::uint32_t>(rng.next())));
    }
    g.extras = {a, b, c, d, e, f};
  }
  return g;
}

Camera front_camera(int width, int height, double fx) {
  Camera c;
  c.name = "front";
  c.width = width;
  c.height = height;
  c.fx = c.fy = fx;
  c.cx = width / 2.0;
  c.cy = height / 2.0;
  return c;
}

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = fs::temp_directory_path() / ("sd_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

ToolRun run_tool(const std::string& args, const fs::path& dir) {
  const fs::path errf = dir / "stderr.txt";
  const std::string cmd = std::string(SD_TOOLS_DIR) + "/" + args + " 2> " + errf.string() + " > /dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_bytes(errf)};
}

fs::path shared_data() { return fs::path(SD_SHARED_DATA); }

void skip(const std::string& why) {
  std::printf("SKIPPED: %s\n", why.c_str());
  std::fflush(stdout);
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

Gaussians random_gaussians(int n, int degree, Rng& rng) {
  Gaussians g;
  g.resize(n, degree);
  for (int i = 0; i < n; ++i) {
    g.means.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal());
    g.rotations.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal()), static_cast<float>(rng.normal());
    for (int k = 0; k < 3; ++k) g.log_scales(i, k) = static_cast<float>(rng.uniform(-4, -1));
    g.opacity_logits(i) = static_cast<float>(rng.normal());
    for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.3 * rng.normal());
  }
  return g;
}

Mesh sphere_mesh(double radius, double step, double half_box, const Eigen::Vector3d& centre) {
  return mesh_implicit([&](const Eigen::Vector3d& p) { return (p - centre).norm() - radius; },
                       centre.array() - half_box, centre.array() + half_box, step);
}

Mesh sphere_cage(double step) { return sphere_mesh(1.0, step, 1.3); }

}  // namespace sd::test
