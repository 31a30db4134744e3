#pragma once
// A tiny rendered radiance-field dataset for the radiance tests (training runs of seconds).
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>

#include <algorithm>
#include <cmath>

namespace sd::test {

// A few large coloured Gaussians inside [−0.8, 0.8]³ (moved to `at` and scaled by `scale`),
// rendered with alpha from an orbit; the box is [−1, 1]³ moved and scaled alike.
inline Dataset tiny_dataset(int views, int size, const Eigen::Vector3f& at = Eigen::Vector3f::Zero(), float scale = 1) {
  Gaussians g;
  g.resize(6, 0);
  const float pos[6][3] = {{0, 0, 0},        {0.5f, 0, 0},        {-0.4f, 0.3f, 0.1f},
                           {0, -0.4f, 0.3f}, {0.1f, 0.4f, -0.4f}, {-0.3f, -0.3f, -0.3f}};
  for (int i = 0; i < 6; ++i) {
    g.means.row(i) << pos[i][0] * scale + at.x(), pos[i][1] * scale + at.y(), pos[i][2] * scale + at.z();
    g.log_scales.row(i).setConstant(std::log(0.18f * scale));
    g.opacity_logits(i) = 3.0f;
    g.sh(i, 0) = static_cast<float>((i % 3 == 0 ? 1.2 : -0.8));
    g.sh(i, 1) = static_cast<float>((i % 3 == 1 ? 1.2 : -0.8));
    g.sh(i, 2) = static_cast<float>((i % 3 == 2 ? 1.2 : -0.8));
  }
  OrbitOptions oo;
  oo.count = views, oo.width = size, oo.height = size, oo.elevation_deg = 25;
  Dataset d;
  d.box_lo = {at.x() - scale, at.y() - scale, at.z() - scale},
  d.box_hi = {at.x() + scale, at.y() + scale, at.z() + scale};
  Rasterizer r;
  RenderResult out;
  RasterOptions ro;
  for (const Camera& c : orbit_cameras(g.means, oo)) {
    r.render(g, c, ro, out);
    Image im(size, size, 4);
    for (int p = 0; p < size * size; ++p) {
      const float a = out.alpha[static_cast<std::size_t>(p)];
      for (int k = 0; k < 3; ++k)
        im.data[4 * p + k] =
            a > 0 ? std::min(1.0f, out.rgb[3 * p + k] / a) : 0.0f;  // un-premultiply (black background)
      im.data[4 * p + 3] = a;
    }
    d.cameras.push_back(c);
    d.images.push_back(std::move(im));
  }
  return d;
}
inline Image over(const Image& rgba, float bg) {
  Image o(rgba.width, rgba.height, 3);
  for (int p = 0; p < rgba.width * rgba.height; ++p)
    for (int k = 0; k < 3; ++k)
      o.data[3 * p + k] = rgba.data[4 * p + k] * rgba.data[4 * p + 3] + bg * (1 - rgba.data[4 * p + 3]);
  return o;
}

}  // namespace sd::test
