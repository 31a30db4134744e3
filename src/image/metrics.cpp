#include <sd/core/error.h>
#include <sd/core/image/metrics.h>

#include <cmath>
#include <string>
#include <vector>

namespace sd {

namespace {
void check_pair(const Image& a, const Image& b, const char* what) {
  if (a.width != b.width || a.height != b.height)
    throw InvalidInput(std::string(what) + ": images of different sizes (" + std::to_string(a.width) + "x" +
                       std::to_string(a.height) + " and " + std::to_string(b.width) + "x" + std::to_string(b.height) +
                       ")");
  if (a.channels < 3 || b.channels < 3) throw InvalidInput(std::string(what) + ": RGB images needed");
}
}  // namespace

double psnr(const Image& a, const Image& b) {
  check_pair(a, b, "psnr");
  double se = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int c = 0; c < 3; ++c) {
        const double e = static_cast<double>(a.at(x, y, c)) - b.at(x, y, c);
        se += e * e;
      }
  const double mse = se / (3.0 * a.width * a.height);
  return mse > 0 ? -10 * std::log10(mse) : 200.0;
}

double ssim(const Image& a, const Image& b) {
  check_pair(a, b, "ssim");
  constexpr int kR = 5;  // 11×11 window
  if (a.width < 2 * kR + 1 || a.height < 2 * kR + 1) throw InvalidInput("ssim: images must be at least 11x11");
  double w1[2 * kR + 1], sum = 0;
  for (int i = -kR; i <= kR; ++i) sum += (w1[i + kR] = std::exp(-(i * i) / (2 * 1.5 * 1.5)));
  for (double& v : w1) v /= sum;
  const double C1 = 0.01 * 0.01, C2 = 0.03 * 0.03;
  const int W = a.width, H = a.height, ow = W - 2 * kR, oh = H - 2 * kR;
  double total = 0;
  std::vector<double> sx(static_cast<std::size_t>(ow) * H * 5);
  for (int c = 0; c < 3; ++c) {
    // Separable filtering of x, y, x², y², xy: along rows first, then columns.
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < ow; ++x) {
        double m[5] = {0, 0, 0, 0, 0};
        for (int k = 0; k <= 2 * kR; ++k) {
          const double p = a.at(x + k, y, c), q = b.at(x + k, y, c), w = w1[k];
          m[0] += w * p, m[1] += w * q, m[2] += w * p * p, m[3] += w * q * q, m[4] += w * p * q;
        }
        for (int t = 0; t < 5; ++t) sx[(static_cast<std::size_t>(y) * ow + x) * 5 + t] = m[t];
      }
    for (int y = 0; y < oh; ++y)
      for (int x = 0; x < ow; ++x) {
        double m[5] = {0, 0, 0, 0, 0};
        for (int k = 0; k <= 2 * kR; ++k)
          for (int t = 0; t < 5; ++t) m[t] += w1[k] * sx[(static_cast<std::size_t>(y + k) * ow + x) * 5 + t];
        const double va = m[2] - m[0] * m[0], vb = m[3] - m[1] * m[1], cov = m[4] - m[0] * m[1];
        total += ((2 * m[0] * m[1] + C1) * (2 * cov + C2)) / ((m[0] * m[0] + m[1] * m[1] + C1) * (va + vb + C2));
      }
  }
  return total / (3.0 * ow * oh);
}

}  // namespace sd
