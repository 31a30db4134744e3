// The scalar reference renderer: [3dgs-raster] read literally, one pixel at a time, no tiles
// lists, no SIMD, no early exit per tile, no culling beyond what the reference does. Projection
// is shared with the fast path (projection.h) so that both see the same floats.
#include <sd/splat/fast_exp.h>
#include <sd/splat/rasterizer.h>

#include <numeric>

#include "projection.h"

namespace sd {

RenderResult render_reference(const Gaussians& g, const Camera& cam, const RasterOptions& o) {
  using namespace sd::detail;
  const View v = make_view(cam);
  const int degree = std::clamp(std::min(g.sh_degree, o.sh_degree), 0, 3);
  const std::size_t N = static_cast<std::size_t>(g.size());
  std::vector<Splat2D> s(N);
  std::vector<std::int32_t> rect(4 * N);
  std::vector<std::uint32_t> key(N);
  std::vector<std::size_t> visible;
  for (std::size_t i = 0; i < N; ++i) {
    preprocess_one(g, static_cast<Eigen::Index>(i), v, o, degree, s[i], &rect[4 * i], key[i]);
    if (rect[4 * i + 2] > rect[4 * i] && rect[4 * i + 3] > rect[4 * i + 1]) visible.push_back(i);
  }
  std::stable_sort(visible.begin(), visible.end(), [&](std::size_t a, std::size_t b) { return s[a].z < s[b].z; });

  RenderResult res;
  res.width = v.W;
  res.height = v.H;
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  res.rgb.assign(3 * P, 0.0f);
  res.alpha.assign(P, 0.0f);
  res.depth.assign(P, 0.0f);
  res.contributors.assign(P, 0);
  res.stats.visible = visible.size();
  for (int py = 0; py < v.H; ++py)
    for (int px = 0; px < v.W; ++px) {
      const int tx = px / kTile, ty = py / kTile;
      float T = 1.0f, C[3] = {0, 0, 0}, D = 0.0f;
      std::uint32_t n = 0;
      for (std::size_t i : visible) {
        const std::int32_t* rc = &rect[4 * i];
        if (tx < rc[0] || tx >= rc[2] || ty < rc[1] || ty >= rc[3]) continue;
        const Splat2D& q = s[i];
        const float dx = q.mx - static_cast<float>(px), dy = q.my - static_cast<float>(py);
        const float power = -0.5f * (q.ca * dx * dx + q.cc * dy * dy) - q.cb * dx * dy;
        if (power > 0.0f) continue;
        const float alpha = std::min(0.99f, q.opacity * fast_exp(power));
        if (alpha < 1.0f / 255.0f) continue;
        const float test_T = T * (1.0f - alpha);
        if (test_T < 0.0001f) break;
        C[0] += q.r * alpha * T;
        C[1] += q.g * alpha * T;
        C[2] += q.b * alpha * T;
        D += q.z * (alpha * T);
        T = test_T;
        ++n;
      }
      const std::size_t p = static_cast<std::size_t>(py) * v.W + px;
      for (int c = 0; c < 3; ++c) res.rgb[3 * p + c] = C[c] + T * o.background[c];
      res.alpha[p] = 1.0f - T;
      res.depth[p] = T < 1.0f ? D / (1.0f - T) : 0.0f;
      res.contributors[p] = n;
      res.stats.blended += n;
      res.stats.covered_pixels += res.alpha[p] > 1.0f / 255.0f;
    }
  return res;
}

}  // namespace sd
