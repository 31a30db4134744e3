#pragma once
// Test fixtures built in code: random scenes, cameras, temporary directories, shared data paths.
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <filesystem>
#include <string>

namespace sd::test {

struct RandomSceneOptions {
  long count = 500;
  int sh_degree = 3;
  double depth_lo = 2.0, depth_hi = 8.0;  ///< view depth range for a camera at the origin
  double spread = 1.2;                    ///< |x/z|, |y/z| up to this (beyond ±1 is off-screen)
  double log_scale_mean = -3.0, log_scale_sd = 0.6;
  double near_fraction = 0.0;  ///< fraction placed around the near plane (z in [0.05, 0.5])
  bool extras = false;         ///< add extra properties of several types
  std::uint64_t seed = 1;
};

/// Random overlapping Gaussians in front of a camera at the origin looking down +z.
Gaussians random_scene(const RandomSceneOptions& o);

/// Gaussians with standard-normal centres and random rotations, log-scales in [−4, −1], logits
/// and SH coefficients (σ 0.3): a scene without a camera, for transport and I/O tests.
Gaussians random_gaussians(int n, int sh_degree, Rng& rng);

/// The sphere |x − centre| = radius meshed by marching tetrahedra over centre ± half_box at `step`
/// (closed, manifold, outward).
Mesh sphere_mesh(double radius, double step, double half_box, const Eigen::Vector3d& centre = Eigen::Vector3d::Zero());

/// The unit sphere as a coarse cage (sphere_mesh(1, step, 1.3)): 0.3 gives a few hundred faces.
Mesh sphere_cage(double step);

/// Camera at the origin looking down +z (identity pose), principal point at the centre.
Camera front_camera(int width, int height, double fx);

/// A fresh empty directory under the system temp dir, removed at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// A tool's exit code (−1 when killed by a signal) and what it wrote to stderr.
struct ToolRun {
  int code;
  std::string err;
};
/// Runs "<tool> <args…>" from the build's tool folder (args: the whole command line after the
/// folder, "cagebuild in.obj -o c.obj"), stdout discarded, stderr kept in dir/stderr.txt.
ToolRun run_tool(const std::string& args, const std::filesystem::path& dir);

/// ../shared/data path (may not exist: tests skip then).
std::filesystem::path shared_data();

/// Writes `text` to a file.
void write_text(const std::filesystem::path& p, const std::string& text);

/// Ends a test whose peer tool (blender, chromium, node's splat-transform) is absent: prints
/// "SKIPPED: <why>" on its own line, which the peer-tool ctest entries (tests/CMakeLists.txt,
/// SKIP_REGULAR_EXPRESSION) report as skipped rather than passed. Use as `return skip(...)`.
void skip(const std::string& why);
/// Reads a whole file as bytes.
std::string read_bytes(const std::filesystem::path& p);

/// Max absolute difference between two float vectors (sizes must match).
double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace sd::test
