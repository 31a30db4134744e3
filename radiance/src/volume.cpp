#include <sd/radiance/volume.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace sd {

Composite composite(const float* sigma, const float* rgb, const float* t, const float* dt, int n,
                    const std::array<float, 3>& bg, float min_transmittance) {
  Composite c;
  double T = 1, depth = 0;
  double col[3] = {0, 0, 0};
  int i = 0;
  for (; i < n; ++i) {
    if (T < min_transmittance) break;
    const double alpha = 1 - std::exp(-static_cast<double>(sigma[i]) * dt[i]);
    const double w = T * alpha;
    for (int k = 0; k < 3; ++k) col[k] += w * rgb[3 * i + k];
    depth += w * t[i];
    T *= 1 - alpha;
  }
  c.used = i;
  for (int k = 0; k < 3; ++k)
    c.rgb[static_cast<std::size_t>(k)] = static_cast<float>(col[k] + T * bg[static_cast<std::size_t>(k)]);
  c.opacity = static_cast<float>(1 - T);
  c.depth = c.opacity > 0 ? static_cast<float>(depth / (1 - T)) : 0.0f;
  return c;
}

void composite_backward(const float* sigma, const float* rgb, const float* dt, int n, const std::array<float, 3>& bg,
                        const Composite& c, const std::array<float, 3>& g, float d_opacity, float* d_sigma,
                        float* d_rgb) {
  // Walk front to back keeping the colour still to come, S_i = C − Σ_{k≤i} w_k c_k
  // (which includes T_end · background); opacity = 1 − T_end gives ∂/∂σ_i = δ_i T_end.
  const double T_end = 1 - static_cast<double>(c.opacity);
  double rest[3] = {c.rgb[0], c.rgb[1], c.rgb[2]};
  double T = 1;
  for (int i = 0; i < n; ++i) {
    if (i >= c.used) {
      d_sigma[i] = 0;
      d_rgb[3 * i] = d_rgb[3 * i + 1] = d_rgb[3 * i + 2] = 0;
      continue;
    }
    const double alpha = 1 - std::exp(-static_cast<double>(sigma[i]) * dt[i]);
    const double w = T * alpha, T_next = T * (1 - alpha);
    double dot = 0;
    for (int k = 0; k < 3; ++k) {
      rest[k] -= w * rgb[3 * i + k];
      d_rgb[3 * i + k] = static_cast<float>(w * g[static_cast<std::size_t>(k)]);
      dot += (T_next * rgb[3 * i + k] - rest[k]) * g[static_cast<std::size_t>(k)];
    }
    d_sigma[i] = static_cast<float>(dt[i] * (dot + d_opacity * T_end));
    T = T_next;
  }
  (void)bg;
}

bool clip_ray_box(const float o[3], const float d[3], const float lo[3], const float hi[3], float& t_near,
                  float& t_far) {
  float a = 0, b = std::numeric_limits<float>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0) {
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    const float inv = 1 / d[k];
    float t0 = (lo[k] - o[k]) * inv, t1 = (hi[k] - o[k]) * inv;
    if (t0 > t1) std::swap(t0, t1);
    a = std::max(a, t0), b = std::min(b, t1);
    if (a > b) return false;
  }
  t_near = a, t_far = b;
  return true;
}

}  // namespace sd
