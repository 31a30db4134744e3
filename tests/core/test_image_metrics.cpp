// PSNR and SSIM against direct evaluations of their definitions.
#include <sd/core/error.h>
#include <sd/core/image/metrics.h>
#include <sd/core/rng.h>

#include <catch2/catch.hpp>
#include <cmath>

using namespace sd;

TEST_CASE("PSNR and SSIM follow their definitions", "[core][metrics]") {
  Rng rng(1);
  Image a(23, 17, 3), b(23, 17, 4);
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 23; ++x)
      for (int c = 0; c < 3; ++c) {
        a.at(x, y, c) = static_cast<float>(0.5 + 0.4 * std::sin(0.3 * x + c) * std::cos(0.2 * y));
        b.at(x, y, c) = static_cast<float>(std::clamp(a.at(x, y, c) + 0.05 * rng.normal(), 0.0, 1.0));
      }
  // PSNR: 10 log10(1 / MSE).
  double se = 0;
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 23; ++x)
      for (int c = 0; c < 3; ++c) se += std::pow(double(a.at(x, y, c)) - b.at(x, y, c), 2);
  CHECK(psnr(a, b) == Approx(10 * std::log10(3.0 * 23 * 17 / se)).epsilon(1e-12));
  CHECK(psnr(a, a) == 200);
  // SSIM by the definition: for each valid 11×11 window, the Gaussian-weighted statistics.
  double total = 0;
  int count = 0;
  for (int c = 0; c < 3; ++c)
    for (int y0 = 0; y0 + 11 <= 17; ++y0)
      for (int x0 = 0; x0 + 11 <= 23; ++x0) {
        double ws = 0, ma = 0, mb = 0, saa = 0, sbb = 0, sab = 0;
        for (int dy = 0; dy < 11; ++dy)
          for (int dx = 0; dx < 11; ++dx) {
            const double w = std::exp(-((dx - 5) * (dx - 5) + (dy - 5) * (dy - 5)) / (2 * 1.5 * 1.5));
            const double p = a.at(x0 + dx, y0 + dy, c), q = b.at(x0 + dx, y0 + dy, c);
            ws += w, ma += w * p, mb += w * q, saa += w * p * p, sbb += w * q * q, sab += w * p * q;
          }
        ma /= ws, mb /= ws, saa = saa / ws - ma * ma, sbb = sbb / ws - mb * mb, sab = sab / ws - ma * mb;
        const double C1 = 1e-4, C2 = 9e-4;
        total += (2 * ma * mb + C1) * (2 * sab + C2) / ((ma * ma + mb * mb + C1) * (saa + sbb + C2));
        ++count;
      }
  CHECK(ssim(a, b) == Approx(total / count).epsilon(1e-9));
  CHECK(ssim(a, a) == Approx(1.0).epsilon(1e-12));
  CHECK(ssim(a, b) < 0.99);
  CHECK_THROWS_WITH(psnr(a, Image(5, 5, 3)), Catch::Contains("different sizes"));
  CHECK_THROWS_WITH(ssim(Image(8, 8, 3), Image(8, 8, 3)), Catch::Contains("at least 11x11"));
}
