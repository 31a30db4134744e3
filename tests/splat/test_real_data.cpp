// Real scene from ../shared/data (skipped when it is absent).
#include <sd/core/image/metrics.h>
#include <sd/core/mesh/implicit.h>
#include <sd/splat/camera.h>
#include <sd/splat/deform.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "fixtures.h"
#include "independent_render.h"

using namespace sd;
namespace fs = std::filesystem;

TEST_CASE("bulba.ply loads, round-trips byte for byte and renders sensibly", "[splat][real]") {
  const fs::path path = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(path)) {
    WARN("skipped: " << path << " not found");
    return;
  }
  const LoadedScene loaded = load_gaussians(path);
  const Gaussians& g = loaded.gaussians;
  CHECK(g.size() == 11982);
  CHECK(g.sh_degree == 3);
  CHECK(g.extras.size() == 3);  // nx ny nz
  CHECK(g.comments.size() == 1);
  int zero_opacity = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i) zero_opacity += std::isinf(g.opacity_logits(i));
  CHECK(zero_opacity == 11);  // pruned Gaussians stored with a −inf logit

  test::TempDir d;
  write_gaussians(d / "copy.ply", g);
  CHECK(test::read_bytes(d / "copy.ply") == test::read_bytes(path));

  OrbitOptions oo;
  oo.count = 4;
  oo.width = oo.height = 160;
  const auto cams = orbit_cameras(g.means, oo);
  for (const Camera& cam : cams) {
    const RenderResult r = render(g, cam);
    // The object fills a good part of the frame, with real colour, and matches the reference.
    CHECK(r.stats.covered_pixels > 0.2 * 160 * 160);
    CHECK(r.stats.covered_pixels < 0.95 * 160 * 160);
    double mean = 0;
    for (float v : r.rgb) mean += v;
    mean /= r.rgb.size();
    CHECK(mean > 0.05);
    CHECK(mean < 0.9);
    const RenderResult ref = render_reference(g, cam);
    CHECK(test::max_abs_diff(r.rgb, ref.rgb) <= 1e-5);
    CHECK(r.contributors == ref.contributors);
  }
}

TEST_CASE("bulba renders agree with an independent double-precision implementation to 8-bit rounding",
          "[splat][real]") {
  const fs::path path = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(path)) {
    WARN("skipped: " << path << " not found");
    return;
  }
  const Gaussians g = read_gaussians(path);
  OrbitOptions oo;
  oo.count = 3;
  oo.width = 120;
  oo.height = 100;
  oo.elevation_deg = 35;
  const double bg[3] = {0.2, 0.3, 0.4};
  RasterOptions ro;
  ro.background = {0.2f, 0.3f, 0.4f};
  std::size_t total = 0, equal = 0, within_one = 0;
  for (const Camera& cam : orbit_cameras(g.means, oo)) {
    const RenderResult r = render(g, cam, ro);
    const std::vector<double> ref = test::independent_render(g, cam, bg);
    for (std::size_t k = 0; k < ref.size(); ++k) {
      const int a = quantize_u8(r.rgb[k]), b = quantize_u8(static_cast<float>(ref[k]));
      ++total;
      equal += a == b;
      within_one += std::abs(a - b) <= 1;
    }
  }
  INFO("equal " << equal << ", within one level " << within_one << " of " << total);
  CHECK(within_one >= 0.9999 * total);
  CHECK(equal >= 0.999 * total);
}

TEST_CASE("bulba through a rigidly turned cage renders, from the turned camera, the original image",
          "[splat][real][deform]") {
  const fs::path path = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(path)) {
    WARN("skipped: " << path << " not found");
    return;
  }
  const Gaussians g = read_gaussians(path);
  // A sphere cage around the scene's robust bounds (the far floaters stay outside, kept as they are).
  OrbitOptions oo;
  oo.count = 1;
  oo.width = 240, oo.height = 240;
  const Camera cam = orbit_cameras(g.means, oo)[0];
  const Eigen::Vector3d lo = g.means.colwise().minCoeff().cast<double>(),
                        hi = g.means.colwise().maxCoeff().cast<double>();
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  const double r = 0.75 * (hi - lo).norm();
  const Mesh cage = mesh_implicit([&](const Eigen::Vector3d& p) { return (p - c).norm() - r; }, c.array() - 1.1 * r,
                                  c.array() + 1.1 * r, 0.3 * r);
  const Eigen::Matrix3d Q =
      Eigen::AngleAxisd(50 * M_PI / 180, Eigen::Vector3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
  Mesh target = cage;
  target.V = ((cage.V.rowwise() - c.transpose()) * Q.transpose()).rowwise() + c.transpose();
  Gaussians moved = g;
  const DeformStats st = deform_gaussians(moved, cage, target);
  CHECK(st.inside == static_cast<std::size_t>(g.size()));
  CHECK(st.inverted == 0);
  Camera turned = cam;
  turned.set_pose(Q * (cam.centre() - c) + c, Q * cam.camera_to_world());
  Rasterizer rasterizer;
  RasterOptions ro;
  RenderResult a, b;
  rasterizer.render(g, cam, ro, a);
  rasterizer.render(moved, turned, ro, b);
  const double p = psnr(a.rgb_image(), b.rgb_image());
  INFO("PSNR " << p << " dB");
  CHECK(p >= 40);
}

TEST_CASE("bulba.ply through our compressed PLY and SPZ renders close to the original", "[splat][real][formats]") {
  const fs::path path = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(path)) {
    WARN("skipped: " << path << " not found");
    return;
  }
  const Gaussians g = read_gaussians(path);
  OrbitOptions oo;
  oo.count = 3;
  oo.width = oo.height = 256;
  oo.up = Eigen::Vector3d(0, -1, 0);
  const std::vector<Camera> cams = orbit_cameras(g.means, oo);
  test::TempDir d;
  for (const char* name : {"b.compressed.ply", "b.spz"}) {
    INFO(name);
    const WriteSummary s = write_gaussians(d / name, g);
    const Gaussians back = read_gaussians(d / name);
    REQUIRE(back.size() == g.size());
    int properties = 0;
    for (const auto& what : s.dropped) properties += what.rfind("property ", 0) == 0;
    CHECK(properties == 3);  // nx ny nz: the formats have no room for extras
    double worst = 1e9;
    for (const Camera& c : cams) {
      const RenderResult a = render(g, c), b = render(back, c);
      worst = std::min(worst, psnr(b.rgb_image(), a.rgb_image()));
    }
    INFO("worst PSNR " << worst << " dB");
    CHECK(worst > 40.0);
  }
}

namespace {
// The cage's vertices turned about `axis` through its box's centre by an angle growing linearly
// along `along` from −degrees to +degrees (a twist when the two are equal, a bend otherwise).
Mesh turned_along(const Mesh& cage, int axis, int along, double degrees) {
  const Eigen::Vector3d lo = cage.V.colwise().minCoeff(), hi = cage.V.colwise().maxCoeff(), c = 0.5 * (lo + hi);
  Mesh t = cage;
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    const Eigen::Vector3d p = cage.V.row(i).transpose() - c;
    const double s = 2 * p(along) / (hi(along) - lo(along));
    t.V.row(i) = (Eigen::AngleAxisd(degrees * M_PI / 180 * s, Eigen::Vector3d::Unit(axis)) * p + c).transpose();
  }
  return t;
}
}  // namespace

TEST_CASE("bulba.ply twisted and bent through the grid binding renders as through the exact one",
          "[splat][real][grid]") {
  const fs::path path = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(path)) {
    WARN("skipped: " << path << " not found");
    return;
  }
  const Gaussians g = read_gaussians(path);
  SplatCageOptions co;
  co.cage.simplify.target_vertices = 150;
  const Mesh cage = build_splat_cage(g, co).cage;
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  OrbitOptions oo;
  oo.count = 2;
  oo.width = oo.height = 256;
  oo.up = Eigen::Vector3d(0, -1, 0);
  const std::vector<Camera> cams = orbit_cameras(g.means, oo);
  for (const auto& [name, target] :
       std::vector<std::pair<std::string, Mesh>>{{"twist 25 deg about y", turned_along(cage, 1, 1, 25)},
                                                 {"bend 25 deg about z along x", turned_along(cage, 2, 0, 25)}}) {
    INFO(name);
    DeformOptions o;
    Gaussians exact = g, grid = g;
    deform_gaussians(exact, cage, target, o);
    o.binding = BindingKind::Grid;
    o.grid.cells = 96;
    o.grid.max_node_share = 1e9;  // a 12k scene: the grid even where the exact binding is cheaper
    const DeformStats sg = deform_gaussians(grid, cage, target, o);
    REQUIRE(sg.grid);
    INFO("interpolated " << sg.grid_stats.points_interpolated << " of " << g.size());
    CHECK(sg.grid_stats.points_interpolated > static_cast<std::size_t>(g.size()) / 3);
    double worst = 0;
    for (Eigen::Index i = 0; i < g.size(); ++i)
      worst = std::max(worst, static_cast<double>((grid.means.row(i) - exact.means.row(i)).norm()) / diag);
    CHECK(worst < 3 * o.grid.position_tolerance);
    double psnr_min = 1e9;
    for (const Camera& c : cams)
      psnr_min = std::min(psnr_min, psnr(render(grid, c).rgb_image(), render(exact, c).rgb_image()));
    INFO("worst PSNR " << psnr_min << " dB");
    CHECK(psnr_min >= 50);
    WARN(name << ": " << sg.grid_stats.points_interpolated << " of " << g.size() << " interpolated, centres within "
              << worst << " of the diagonal, worst PSNR " << psnr_min << " dB");
  }
}
