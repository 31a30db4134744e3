#include <sd/core/rng.h>
#include <sd/splat/sh.h>

#include <catch2/catch.hpp>
#include <cmath>

#include "independent_render.h"

using namespace sd;

using test::sh_basis;

TEST_CASE("SH colour matches the textbook basis for random coefficients and directions", "[splat][sh]") {
  Rng rng(11);
  for (int degree = 0; degree <= 3; ++degree) {
    const int K = (degree + 1) * (degree + 1);
    for (int trial = 0; trial < 500; ++trial) {
      float coeffs[48];
      for (float& c : coeffs) c = static_cast<float>(rng.normal() * 0.5);
      Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      d.normalize();
      const auto rgb = eval_sh_color(degree, coeffs, static_cast<float>(d.x()), static_cast<float>(d.y()),
                                     static_cast<float>(d.z()));
      for (int c = 0; c < 3; ++c) {
        double expect = 0.5;
        for (int k = 0; k < K; ++k) expect += sh_basis(k, d.x(), d.y(), d.z()) * coeffs[3 * k + c];
        expect = std::max(expect, 0.0);
        CHECK(rgb[c] == Approx(expect).margin(2e-6));
      }
    }
  }
}

TEST_CASE("the reference SH basis is orthonormal on the sphere", "[splat][sh]") {
  // Fibonacci-sphere quadrature of ∫ Y_i Y_j over the unit sphere.
  const int n = 40000;
  double gram[16][16] = {};
  for (int s = 0; s < n; ++s) {
    const double z = 1.0 - (2.0 * s + 1.0) / n, r = std::sqrt(1 - z * z), phi = s * M_PI * (3.0 - std::sqrt(5.0));
    const double x = r * std::cos(phi), y = r * std::sin(phi);
    for (int i = 0; i < 16; ++i)
      for (int j = 0; j < 16; ++j) gram[i][j] += sh_basis(i, x, y, z) * sh_basis(j, x, y, z) * 4 * M_PI / n;
  }
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) CHECK(gram[i][j] == Approx(i == j ? 1.0 : 0.0).margin(1e-3));
}

TEST_CASE("negative SH colour is clamped at zero but not above one", "[splat][sh]") {
  float coeffs[3] = {-10.f, 10.f, 0.f};
  const auto rgb = eval_sh_color(0, coeffs, 0, 0, 1);
  CHECK(rgb[0] == 0.0f);
  CHECK(rgb[1] == Approx(0.5 + 10 * 0.28209479177387814));
  CHECK(rgb[2] == 0.5f);
}
