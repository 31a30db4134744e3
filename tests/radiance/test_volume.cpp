// Volume rendering: an analytic constant-density slab, gradients against finite differences,
// early termination, ray–box clipping.
#include <sd/core/rng.h>
#include <sd/radiance/volume.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

using namespace sd;

TEST_CASE("a constant-density slab has transmittance exp(−σ·d) whatever the sampling", "[radiance][volume]") {
  const float sigma = 3.0f, d = 0.7f, t0 = 1.5f;
  const std::array<float, 3> bg{0.1f, 0.2f, 0.9f}, col{0.8f, 0.4f, 0.2f};
  for (int n : {1, 7, 64, 500}) {
    INFO(n << " samples");
    std::vector<float> s(static_cast<std::size_t>(n), sigma), rgb, t, dt;
    for (int i = 0; i < n; ++i) {
      rgb.insert(rgb.end(), col.begin(), col.end());
      dt.push_back(d / n);
      t.push_back(t0 + (i + 0.5f) * d / n);
    }
    const Composite c = composite(s.data(), rgb.data(), t.data(), dt.data(), n, bg, 0.0f);
    const double T = std::exp(-sigma * d);
    CHECK(c.opacity == Approx(1 - T).epsilon(1e-6));
    for (int k = 0; k < 3; ++k)
      CHECK(c.rgb[static_cast<std::size_t>(k)] == Approx(col[k] * (1 - T) + T * bg[k]).epsilon(1e-6));
    CHECK(c.used == n);
  }
  // The expected depth of a dense slab sampled finely: ∫ t σ e^{−σ(t−t0)} dt / (1 − T).
  const int n = 4000;
  std::vector<float> s(n, sigma), rgb(3 * n, 0.5f), t, dt(n, d / n);
  for (int i = 0; i < n; ++i) t.push_back(t0 + (i + 0.5f) * d / n);
  const Composite c = composite(s.data(), rgb.data(), t.data(), dt.data(), n, bg, 0.0f);
  const double T = std::exp(-sigma * d);
  const double expect = t0 + (1 - T * (1 + sigma * d)) / (sigma * (1 - T));
  CHECK(c.depth == Approx(expect).epsilon(1e-4));
  // Nothing there: background and zero opacity/depth.
  std::vector<float> z(5, 0.0f), zc(15, 0.3f), zt = {1, 2, 3, 4, 5}, zd(5, 1.0f);
  const Composite e = composite(z.data(), zc.data(), zt.data(), zd.data(), 5, bg);
  CHECK(e.opacity == 0);
  CHECK(e.depth == 0);
  CHECK(e.rgb[2] == Approx(0.9f));
}

TEST_CASE("compositing stops once the transmittance is below the threshold", "[radiance][volume]") {
  std::vector<float> s(100, 50.0f), rgb(300, 1.0f), t(100), dt(100, 0.05f);
  for (int i = 0; i < 100; ++i) t[static_cast<std::size_t>(i)] = 0.05f * i;
  const Composite c = composite(s.data(), rgb.data(), t.data(), dt.data(), 100, {0, 0, 0}, 1e-4f);
  // exp(−2.5 k) < 1e-4 from k = 4 on: four samples, then it stops.
  CHECK(c.used == 4);
  CHECK(c.opacity > 1 - 1e-4);
}

TEST_CASE("compositing gradients match finite differences", "[radiance][volume]") {
  Rng rng(9);
  const int n = 24;
  std::vector<float> s(n), rgb(3 * n), t(n), dt(n);
  for (int i = 0; i < n; ++i) {
    s[static_cast<std::size_t>(i)] = static_cast<float>(rng.uniform(0, 4));
    dt[static_cast<std::size_t>(i)] = 0.05f;
    t[static_cast<std::size_t>(i)] = 1 + 0.05f * i;
    for (int k = 0; k < 3; ++k) rgb[static_cast<std::size_t>(3 * i + k)] = static_cast<float>(rng.uniform());
  }
  const std::array<float, 3> bg{0.3f, 0.6f, 0.1f}, g{0.7f, -1.2f, 0.4f};
  const float gop = 0.5f;
  auto loss = [&]() {
    const Composite c = composite(s.data(), rgb.data(), t.data(), dt.data(), n, bg, 0.0f);
    return double(g[0]) * c.rgb[0] + double(g[1]) * c.rgb[1] + double(g[2]) * c.rgb[2] + double(gop) * c.opacity;
  };
  const Composite c = composite(s.data(), rgb.data(), t.data(), dt.data(), n, bg, 0.0f);
  std::vector<float> ds(n), dc(3 * n);
  composite_backward(s.data(), rgb.data(), dt.data(), n, bg, c, g, gop, ds.data(), dc.data());
  for (int i = 0; i < n; ++i) {
    const float keep = s[static_cast<std::size_t>(i)], h = 4e-3f;  // the loss is rounded to float: keep h large
    s[static_cast<std::size_t>(i)] = keep + h;
    const double lp = loss();
    s[static_cast<std::size_t>(i)] = keep - h;
    const double lm = loss();
    s[static_cast<std::size_t>(i)] = keep;
    CHECK(ds[static_cast<std::size_t>(i)] == Approx((lp - lm) / (2 * h)).epsilon(2e-3).margin(5e-5));
    for (int k = 0; k < 3; ++k) {
      float& v = rgb[static_cast<std::size_t>(3 * i + k)];
      const float kv = v;
      v = kv + h;
      const double cp = loss();
      v = kv - h;
      const double cm = loss();
      v = kv;
      CHECK(dc[static_cast<std::size_t>(3 * i + k)] == Approx((cp - cm) / (2 * h)).epsilon(2e-3).margin(5e-5));
    }
  }
}

TEST_CASE("rays are clipped to the box they cross", "[radiance][volume]") {
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  float a, b;
  const float o1[3] = {-1, 0.5f, 0.5f}, d1[3] = {1, 0, 0};
  REQUIRE(clip_ray_box(o1, d1, lo, hi, a, b));
  CHECK(a == Approx(1));
  CHECK(b == Approx(2));
  const float o2[3] = {0.5f, 0.5f, 0.5f}, d2[3] = {0, 0, -1};  // starts inside
  REQUIRE(clip_ray_box(o2, d2, lo, hi, a, b));
  CHECK(a == 0);
  CHECK(b == Approx(0.5));
  const float o3[3] = {-1, 2, 0.5f}, d3[3] = {1, 0, 0};  // parallel, outside the slab in y
  CHECK(!clip_ray_box(o3, d3, lo, hi, a, b));
  const float o4[3] = {2, 2, 2}, d4[3] = {1, 1, 1};  // pointing away
  CHECK(!clip_ray_box(o4, d4, lo, hi, a, b));
}
