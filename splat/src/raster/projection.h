#pragma once
// Internal to sd::splat: per-Gaussian projection shared by the fast and the reference renderer
// ([3dgs-raster], preprocess steps 1-6). Both renderers must see bit-identical projected values;
// what differs between them (binning, sorting, SIMD rows, early exit, ellipse culling) is what
// the tests compare.
#include <immintrin.h>
#include <sd/core/error.h>
#include <sd/splat/camera.h>
#include <sd/splat/fast_exp.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/sh.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "raster_types.h"

namespace sd::detail {

inline View make_view(const Camera& cam) {
  cam.validate("render: camera '" + cam.name + "'");
  View v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.R[3 * r + c] = static_cast<float>(cam.R(r, c));
    v.t[r] = static_cast<float>(cam.t(r));
  }
  v.fx = static_cast<float>(cam.fx);
  v.fy = static_cast<float>(cam.fy);
  v.cx = static_cast<float>(cam.cx - 0.5);
  v.cy = static_cast<float>(cam.cy - 0.5);
  // The reference clamps at ±1.3·tan(fov/2) about a centred principal point; with an off-centre
  // one, each side gets its own limit (equal to the reference when cx = W/2).
  v.tan_fovx_pos = static_cast<float>(1.3 * (cam.width - cam.cx) / cam.fx);
  v.tan_fovx_neg = static_cast<float>(1.3 * cam.cx / cam.fx);
  v.tan_fovy_pos = static_cast<float>(1.3 * (cam.height - cam.cy) / cam.fy);
  v.tan_fovy_neg = static_cast<float>(1.3 * cam.cy / cam.fy);
  const Eigen::Vector3d c = cam.centre();
  for (int k = 0; k < 3; ++k) v.campos[k] = static_cast<float>(c(k));
  v.W = cam.width;
  v.H = cam.height;
  v.tiles_x = (cam.width + kTile - 1) / kTile;
  v.tiles_y = (cam.height + kTile - 1) / kTile;
  return v;
}

namespace {
#include "projection_core.inc"

typedef float vfloat1 __attribute__((vector_size(4)));
typedef std::int32_t vint1 __attribute__((vector_size(4)));

inline ProjectionInput projection_input(const Gaussians& g, const RasterOptions& o) {
  return {g.means.data(),          g.rotations.data(), g.log_scales.data(),
          g.opacity_logits.data(), o.near_plane,       o.antialiased};
}

// Step 6 for a Gaussian project_lanes() left visible: the SH colour seen from the camera centre.
inline void finish_splat(const Gaussians& g, Eigen::Index i, const View& v, int degree, Splat2D& s) {
  float dx = g.means(i, 0) - v.campos[0], dy = g.means(i, 1) - v.campos[1], dz = g.means(i, 2) - v.campos[2];
  const float inv_len = 1.0f / std::sqrt(dx * dx + dy * dy + dz * dz);
  dx *= inv_len;
  dy *= inv_len;
  dz *= inv_len;
  const auto rgb = eval_sh_color(degree, g.sh.data() + i * g.sh.cols(), dx, dy, dz);
  s.r = rgb[0], s.g = rgb[1], s.b = rgb[2];
}

// One Gaussian, the scalar way (the reference renderer's path): the one-lane projection, then
// finish_splat. The fast path runs the projection a register of Gaussians at a time.
inline void preprocess_one(const Gaussians& g, Eigen::Index i, const View& v, const RasterOptions& o, int degree,
                           Splat2D& s, std::int32_t* rect, std::uint32_t& key) {
  project_lanes<vfloat1, vint1>(projection_input(g, o), static_cast<std::size_t>(i), v, &s, rect, &key);
  if (rect[2] > rect[0] && rect[3] > rect[1]) finish_splat(g, i, v, degree, s);
}
}  // namespace

}  // namespace sd::detail
