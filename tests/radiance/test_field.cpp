// The radiance field end to end: shapes, ranges, and parameter gradients through hash grid,
// density MLP, SH direction encoding and colour MLP against finite differences.
#include <sd/core/rng.h>
#include <sd/radiance/field.h>

#include <catch2/catch.hpp>
#include <cmath>

using namespace sd;

// Step of the central differences: 1e-2 leaves O(h²) curvature and ReLU-kink errors of several percent, 1e-3 does not.
static const float kStep = 1e-3f;
TEST_CASE("radiance field gradients match finite differences", "[radiance][field]") {
  FieldConfig c;
  c.grid = {4, 2, 10, 4, 32};
  c.density_hidden = 16, c.geometry_features = 8, c.colour_hidden = 16, c.colour_layers = 2;
  RadianceField f(c, 5);
  // Larger hash values than the ±1e-4 init so the density varies in space.
  Rng rng(6);
  for (float& p : f.grid().params()) p = static_cast<float>(rng.uniform(-1, 1));
  const std::size_t n = 64;
  std::vector<float> x(3 * n), d(3 * n), a(n), b(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
    v.normalize();
    for (int k = 0; k < 3; ++k)
      x[3 * i + k] = static_cast<float>(rng.uniform(0.05, 0.95)), d[3 * i + k] = static_cast<float>(v(k));
    a[i] = static_cast<float>(rng.normal());
    for (int k = 0; k < 3; ++k) b[3 * i + k] = static_cast<float>(rng.normal());
  }
  RadianceField::Batch batch;
  std::vector<float> sigma(n), rgb(3 * n);
  auto loss = [&]() {
    f.forward(x.data(), d.data(), n, sigma.data(), rgb.data(), batch, 1);
    double s = 0;
    for (std::size_t i = 0; i < n; ++i) {
      s += double(a[i]) * sigma[i];
      for (int k = 0; k < 3; ++k) s += double(b[3 * i + k]) * rgb[3 * i + k];
    }
    return s;
  };
  loss();
  for (std::size_t i = 0; i < n; ++i) {
    REQUIRE(sigma[i] > 0);
    for (int k = 0; k < 3; ++k) REQUIRE((rgb[3 * i + k] > 0 && rgb[3 * i + k] < 1));
  }
  RadianceField::Gradients g;
  g.reset(f);
  f.backward(batch, a.data(), b.data(), g, 1);
  auto check = [&](std::vector<float>& params, const std::vector<float>& grad, const char* what, std::size_t stride) {
    INFO(what);
    double worst = 0, scale = 0;
    for (std::size_t j = 0; j < params.size(); j += stride) {
      const float keep = params[j], h = kStep * std::max(1.0f, std::abs(keep));
      params[j] = keep + h;
      const double lp = loss();
      params[j] = keep - h;
      const double lm = loss();
      params[j] = keep;
      const double fd = (lp - lm) / (2 * h);
      worst = std::max(worst, std::abs(fd - grad[j]));
      scale = std::max(scale, std::abs(fd));
    }
    INFO("largest |analytic − finite difference| " << worst << " of gradients up to " << scale);
    CHECK(scale > 0);
    CHECK(worst < 2e-2 * scale);
  };
  check(f.colour_mlp().params(), g.colour, "colour MLP", 7);
  check(f.density_mlp().params(), g.density, "density MLP", 5);
  check(f.grid().params(), g.grid, "hash grid", 3);
  std::size_t touched = 0;
  for (auto t : g.touched) touched += t;
  CHECK(touched > 0);
  // density() agrees with forward's σ.
  std::vector<float> s2(n);
  loss();
  f.density(x.data(), n, s2.data(), 1);
  for (std::size_t i = 0; i < n; ++i) CHECK(s2[i] == Approx(sigma[i]).epsilon(1e-6));
}
