#include <catch2/catch.hpp>

#include <sd/core/implicit.h>
#include <sd/splat/sh.h>

#include <cmath>

using namespace sd;

namespace {
// Real SH basis with the Condon–Shortley phase, written from the textbook normalizations
// sqrt((2l+1)/(4π)·(l−|m|)!/(l+|m|)!) in Cartesian form — independent of the constant table.
double basis(int k, double x, double y, double z) {
  const double pi = M_PI;
  switch (k) {
    case 0: return 0.5 * std::sqrt(1.0 / pi);
    case 1: return -std::sqrt(3.0 / (4 * pi)) * y;
    case 2: return std::sqrt(3.0 / (4 * pi)) * z;
    case 3: return -std::sqrt(3.0 / (4 * pi)) * x;
    case 4: return 0.5 * std::sqrt(15.0 / pi) * x * y;
    case 5: return -0.5 * std::sqrt(15.0 / pi) * y * z;
    case 6: return 0.25 * std::sqrt(5.0 / pi) * (3 * z * z - 1);
    case 7: return -0.5 * std::sqrt(15.0 / pi) * x * z;
    case 8: return 0.25 * std::sqrt(15.0 / pi) * (x * x - y * y);
    case 9: return -0.25 * std::sqrt(35.0 / (2 * pi)) * y * (3 * x * x - y * y);
    case 10: return 0.5 * std::sqrt(105.0 / pi) * x * y * z;
    case 11: return -0.25 * std::sqrt(21.0 / (2 * pi)) * y * (5 * z * z - 1);
    case 12: return 0.25 * std::sqrt(7.0 / pi) * z * (5 * z * z - 3);
    case 13: return -0.25 * std::sqrt(21.0 / (2 * pi)) * x * (5 * z * z - 1);
    case 14: return 0.25 * std::sqrt(105.0 / pi) * z * (x * x - y * y);
    case 15: return -0.25 * std::sqrt(35.0 / (2 * pi)) * x * (x * x - 3 * y * y);
  }
  return 0;
}
}  // namespace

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
        for (int k = 0; k < K; ++k) expect += basis(k, d.x(), d.y(), d.z()) * coeffs[3 * k + c];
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
      for (int j = 0; j < 16; ++j) gram[i][j] += basis(i, x, y, z) * basis(j, x, y, z) * 4 * M_PI / n;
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
