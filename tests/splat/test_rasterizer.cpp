#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/splat/fast_exp.h>
#include <sd/splat/rasterizer.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>

#include "fixtures.h"

using namespace sd;

namespace {
void compare(const RenderResult& a, const RenderResult& b) {
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  CHECK(test::max_abs_diff(a.rgb, b.rgb) <= 1e-5);
  CHECK(test::max_abs_diff(a.alpha, b.alpha) <= 1e-5);
  double dmax = 0;
  for (std::size_t p = 0; p < a.depth.size(); ++p)
    dmax = std::max(dmax, std::abs(double(a.depth[p]) - b.depth[p]) / std::max(1.0, double(std::abs(b.depth[p]))));
  CHECK(dmax <= 1e-5);
  CHECK(a.contributors == b.contributors);
  CHECK(a.stats.blended == b.stats.blended);
}
}  // namespace

TEST_CASE("fast_exp is within a few ulp of libm", "[splat][raster]") {
  double worst = 0;
  for (int i = 0; i <= 2000000; ++i) {
    const float x = -80.0f + 88.0f * static_cast<float>(i) / 2000000.0f;
    const double ref = std::exp(static_cast<double>(x));
    worst = std::max(worst, std::abs(fast_exp(x) - ref) / ref);
  }
  CHECK(worst < 4e-7);
  // The vector version computes the very same values.
  typedef float v8f __attribute__((vector_size(32)));
  typedef std::int32_t v8i __attribute__((vector_size(32)));
  v8f v;
  for (int k = 0; k < 8; ++k) v[k] = -0.37f * k - 0.01f;
  const v8f e = fast_exp_v<v8f, v8i>(v);
  for (int k = 0; k < 8; ++k) CHECK(e[k] == fast_exp(v[k]));
}

TEST_CASE("fast_log is within a few ulp of libm", "[splat][raster]") {
  // Over the range the rasterizer uses (ln(255·o) for o in [1/255, 1]) and far beyond it.
  double worst = 0;
  for (int i = 0; i <= 2000000; ++i) {
    const float x = std::exp(-60.0f + 120.0f * static_cast<float>(i) / 2000000.0f);
    const double ref = std::log(static_cast<double>(x));
    worst = std::max(worst, std::abs(fast_log(x) - ref) / std::max(1.0, std::abs(ref)));
  }
  CHECK(worst < 2.5e-7);
  CHECK(fast_log(1.0f) == 0.0f);
  CHECK(std::abs(fast_log(255.0f) - std::log(255.0)) < 1e-6);
  typedef float v8f __attribute__((vector_size(32)));
  typedef std::int32_t v8i __attribute__((vector_size(32)));
  v8f v;
  for (int k = 0; k < 8; ++k) v[k] = 1.0f + 37.3f * k;
  const v8f e = fast_log_v<v8f, v8i>(v);
  for (int k = 0; k < 8; ++k) CHECK(e[k] == fast_log(v[k]));
}

TEST_CASE("thin and faint Gaussians across tile borders lose no blend to the narrowed tile lists", "[splat][raster]") {
  // The fast path lists a Gaussian only in the tiles its 1/255 ellipse reaches, not in its whole
  // 3σ rectangle: long thin Gaussians at every angle and faint ones (whose 1/255 region is far
  // inside 3σ) are where that test decides. The reference draws every Gaussian at every pixel.
  Rng rng(77);
  Gaussians g;
  const int n = 1500;
  g.resize(n, 0);
  for (int i = 0; i < n; ++i) {
    const double z = rng.uniform(2.0, 6.0);
    g.means.row(i) << float(rng.uniform(-0.9, 0.9) * z), float(rng.uniform(-0.9, 0.9) * z), float(z);
    Eigen::Quaternionf q(float(rng.normal()), float(rng.normal()), float(rng.normal()), float(rng.normal()));
    q.normalize();
    g.rotations.row(i) << q.w(), q.x(), q.y(), q.z();
    g.log_scales.row(i) << float(rng.uniform(-2.5, -1.2)), float(rng.uniform(-6.0, -4.5)),
        float(rng.uniform(-6.0, -4.0));
    g.opacity_logits(i) = float(i % 3 == 0 ? rng.uniform(-5.4, -3.0) : rng.uniform(-1.0, 3.0));  // o from 0.0045
    g.sh.row(i) << float(rng.normal()), float(rng.normal()), float(rng.normal());
  }
  for (bool aa : {false, true}) {
    RasterOptions ro;
    ro.antialiased = aa;
    const Camera cam = test::front_camera(150, 110, 120);
    const RenderResult ref = render_reference(g, cam, ro);
    for (SimdLevel simd : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
      if (!simd_supported(simd)) continue;
      ro.simd = simd;
      const RenderResult fast = render(g, cam, ro);
      INFO("simd " << int(simd) << " antialiased " << aa);
      compare(fast, ref);
      CHECK(fast.stats.blended > 20000);
    }
  }
}

TEST_CASE("tiled rasterizer matches the scalar reference", "[splat][raster]") {
  struct Case {
    int w, h, degree;
    double spread, near_fraction;
    bool aa;
    std::array<float, 3> bg;
    double cx_shift;
  };
  const Case cases[] = {
      {64, 48, 0, 0.8, 0.0, false, {0, 0, 0}, 0},          {77, 53, 1, 1.3, 0.1, false, {1, 1, 1}, 0},
      {96, 80, 2, 1.0, 0.2, true, {0.2f, 0.5f, 0.9f}, 0},  {50, 70, 3, 1.6, 0.05, false, {0, 0, 0}, 7.5},
      {33, 17, 3, 0.7, 0.0, true, {0.3f, 0.3f, 0.3f}, -4},
  };
  int seed = 1;
  for (const Case& c : cases) {
    test::RandomSceneOptions o;
    o.count = 700;
    o.sh_degree = c.degree;
    o.spread = c.spread;
    o.near_fraction = c.near_fraction;
    o.seed = seed++;
    o.log_scale_mean = -2.5;  // large enough to overlap heavily at these image sizes
    const Gaussians g = test::random_scene(o);
    Camera cam = test::front_camera(c.w, c.h, 0.9 * c.w);
    cam.cx += c.cx_shift;
    RasterOptions ro;
    ro.background = c.bg;
    ro.antialiased = c.aa;
    const RenderResult ref = render_reference(g, cam, ro);
    for (SimdLevel simd : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
      if (!simd_supported(simd)) {
        WARN("SIMD level " << int(simd) << " not supported here: not tested");
        continue;
      }
      for (int threads : {1, 2}) {
        ro.threads = threads;
        ro.simd = simd;
        const RenderResult fast = render(g, cam, ro);
        INFO("case " << seed - 1 << " simd " << int(simd) << " threads " << threads);
        compare(fast, ref);
        CHECK(fast.stats.blended > 1000);  // the scene really overlaps
      }
    }
  }
}

TEST_CASE("dense scenes terminate early exactly like the reference", "[splat][raster]") {
  // Many opaque Gaussians: most pixels hit T < 1e-4 and stop.
  test::RandomSceneOptions o;
  o.count = 3000;
  o.sh_degree = 1;
  o.spread = 0.5;
  o.log_scale_mean = -0.7;
  Gaussians g = test::random_scene(o);
  g.opacity_logits.setConstant(3.0f);
  const Camera cam = test::front_camera(48, 48, 40);
  const RenderResult fast = render(g, cam), ref = render_reference(g, cam);
  compare(fast, ref);
  int saturated = 0;
  for (float a : fast.alpha) saturated += a > 0.99f;
  CHECK(saturated > 1000);
}

TEST_CASE("a rotated camera sees the rotated scene identically", "[splat][raster]") {
  test::RandomSceneOptions o;
  o.count = 400;
  o.sh_degree = 0;  // view-independent colour so the rotation only moves geometry
  const Gaussians g = test::random_scene(o);
  Camera cam = test::front_camera(64, 64, 60);
  const RenderResult a = render(g, cam);
  // Rotate the world by Q and the camera by Q: the image must not change (up to float rounding).
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Gaussians h = g;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    h.means.row(i) = (Q * g.means.row(i).cast<double>().transpose()).cast<float>().transpose();
    Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
    q = Eigen::Quaterniond(Q) * q;
    h.rotations.row(i) << float(q.w()), float(q.x()), float(q.y()), float(q.z());
  }
  Camera cam2 = cam;
  cam2.R = cam.R * Q.transpose();
  const RenderResult b = render(h, cam2);
  double err = 0;
  for (std::size_t k = 0; k < a.rgb.size(); ++k) err += std::pow(a.rgb[k] - b.rgb[k], 2);
  const double psnr = -10 * std::log10(err / a.rgb.size());
  CHECK(psnr > 50);
}

TEST_CASE("culling: behind the camera, at the near plane and off-screen", "[splat][raster]") {
  Gaussians g;
  g.resize(3, 0);
  g.means.row(0) << 0, 0, -2;     // behind
  g.means.row(1) << 0, 0, 0.19f;  // inside the near plane
  g.means.row(2) << 100, 0, 2;    // far off-screen
  g.log_scales.setConstant(-2);
  g.opacity_logits.setConstant(5);
  const RenderResult r = render(g, test::front_camera(32, 32, 30));
  CHECK(r.stats.visible == 0);
  CHECK(r.stats.blended == 0);
  RasterOptions ro;
  ro.near_plane = 0.1f;
  CHECK(render(g, test::front_camera(32, 32, 30), ro).stats.visible == 1);
}

TEST_CASE("invalid cameras are rejected", "[splat][raster][errors]") {
  Gaussians g;
  g.resize(1, 0);
  Camera c = test::front_camera(0, 10, 5);
  CHECK_THROWS_AS(render(g, c), InvalidInput);
}

TEST_CASE("SH degree cap uses fewer bands", "[splat][raster]") {
  test::RandomSceneOptions o;
  o.count = 200;
  o.sh_degree = 3;
  const Gaussians g = test::random_scene(o);
  Gaussians g0 = g;
  g0.sh_degree = 0;
  g0.sh = g.sh.leftCols(3);
  RasterOptions cap;
  cap.sh_degree = 0;
  const Camera cam = test::front_camera(40, 40, 36);
  CHECK(render(g, cam, cap).rgb == render(g0, cam).rgb);
  CHECK(render(g, cam).rgb != render(g0, cam).rgb);
}

TEST_CASE("an empty scene renders the background", "[splat][raster]") {
  Gaussians g;
  g.resize(0, 2);
  RasterOptions ro;
  ro.background = {0.25f, 0.5f, 0.75f};
  const RenderResult r = render(g, test::front_camera(37, 21, 30), ro);
  REQUIRE(r.rgb.size() == 37u * 21u * 3u);
  for (std::size_t p = 0; p < 37u * 21u; ++p) {
    CHECK(r.rgb[3 * p + 1] == 0.5f);
    CHECK(r.alpha[p] == 0.0f);
    CHECK(r.contributors[p] == 0u);
  }
}

TEST_CASE("a Rasterizer reused across cameras and scenes gives the one-shot results", "[splat][raster]") {
  Rasterizer rast;
  RenderResult out;
  for (int k = 0; k < 3; ++k) {
    test::RandomSceneOptions o;
    o.count = 200 + 300 * k;
    o.sh_degree = k;
    o.seed = 40 + k;
    const Gaussians g = test::random_scene(o);
    const Camera cam = test::front_camera(40 + 20 * k, 30 + 7 * k, 35);
    rast.render(g, cam, {}, out);
    const RenderResult once = render(g, cam);
    CHECK(out.rgb == once.rgb);
    CHECK(out.contributors == once.contributors);
  }
}
