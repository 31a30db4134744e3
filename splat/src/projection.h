#pragma once
// Internal to sd::splat: per-Gaussian projection shared by the fast and the reference renderer
// ([3dgs-raster], preprocess steps 1-6). Both renderers must see bit-identical projected values;
// what differs between them (binning, sorting, SIMD rows, early exit, ellipse culling) is what
// the tests compare.
#include <sd/core/error.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/sh.h>

#include "raster_types.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>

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

inline void preprocess_one(const Gaussians& g, Eigen::Index i, const View& v, const RasterOptions& o, int degree,
                    Splat2D& s, std::int32_t* rect, std::uint32_t& key) {
  rect[0] = rect[1] = rect[2] = rect[3] = 0;
  const float px = g.means(i, 0), py = g.means(i, 1), pz = g.means(i, 2);
  const float vx = v.R[0] * px + v.R[1] * py + v.R[2] * pz + v.t[0];
  const float vy = v.R[3] * px + v.R[4] * py + v.R[5] * pz + v.t[1];
  const float vz = v.R[6] * px + v.R[7] * py + v.R[8] * pz + v.t[2];
  if (!(vz > o.near_plane)) return;

  // 3D covariance Σ = R S Sᵀ Rᵀ from the normalized quaternion (w, x, y, z).
  float qw = g.rotations(i, 0), qx = g.rotations(i, 1), qy = g.rotations(i, 2), qz = g.rotations(i, 3);
  const float qn = 1.0f / std::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
  qw *= qn; qx *= qn; qy *= qn; qz *= qn;
  const float Rq[9] = {1.f - 2.f * (qy * qy + qz * qz), 2.f * (qx * qy - qw * qz), 2.f * (qx * qz + qw * qy),
                       2.f * (qx * qy + qw * qz), 1.f - 2.f * (qx * qx + qz * qz), 2.f * (qy * qz - qw * qx),
                       2.f * (qx * qz - qw * qy), 2.f * (qy * qz + qw * qx), 1.f - 2.f * (qx * qx + qy * qy)};
  const float sc[3] = {std::exp(g.log_scales(i, 0)), std::exp(g.log_scales(i, 1)), std::exp(g.log_scales(i, 2))};
  float M[9];  // R·S
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M[3 * r + c] = Rq[3 * r + c] * sc[c];
  float S3[6];  // xx xy xz yy yz zz
  S3[0] = M[0] * M[0] + M[1] * M[1] + M[2] * M[2];
  S3[1] = M[0] * M[3] + M[1] * M[4] + M[2] * M[5];
  S3[2] = M[0] * M[6] + M[1] * M[7] + M[2] * M[8];
  S3[3] = M[3] * M[3] + M[4] * M[4] + M[5] * M[5];
  S3[4] = M[3] * M[6] + M[4] * M[7] + M[5] * M[8];
  S3[5] = M[6] * M[6] + M[7] * M[7] + M[8] * M[8];

  // EWA: J (with the clamped tx/tz, ty/tz) times the view rotation.
  const float txtz = std::clamp(vx / vz, -v.tan_fovx_neg, v.tan_fovx_pos);
  const float tytz = std::clamp(vy / vz, -v.tan_fovy_neg, v.tan_fovy_pos);
  const float tx = txtz * vz, ty = tytz * vz;
  const float j00 = v.fx / vz, j02 = -(v.fx * tx) / (vz * vz);
  const float j11 = v.fy / vz, j12 = -(v.fy * ty) / (vz * vz);
  float T[6];  // 2×3 = J·W
  for (int c = 0; c < 3; ++c) {
    T[c] = j00 * v.R[c] + j02 * v.R[6 + c];
    T[3 + c] = j11 * v.R[3 + c] + j12 * v.R[6 + c];
  }
  auto quad = [&](const float* a, const float* b) {  // aᵀ Σ b
    const float s0 = S3[0] * b[0] + S3[1] * b[1] + S3[2] * b[2];
    const float s1 = S3[1] * b[0] + S3[3] * b[1] + S3[4] * b[2];
    const float s2 = S3[2] * b[0] + S3[4] * b[1] + S3[5] * b[2];
    return a[0] * s0 + a[1] * s1 + a[2] * s2;
  };
  float a = quad(T, T), b = quad(T, T + 3), c = quad(T + 3, T + 3);
  const float det_orig = a * c - b * b;
  a += 0.3f;
  c += 0.3f;
  const float det = a * c - b * b;
  if (det == 0.0f) return;
  float opacity = sigmoid(g.opacity_logits(i));
  if (o.antialiased) opacity *= std::sqrt(std::max(0.000025f, det_orig / det));
  if (!(opacity >= 1.0f / 255.0f)) return;  // can never pass the α ≥ 1/255 test
  const float det_inv = 1.0f / det;
  const float ca = c * det_inv, cb = -b * det_inv, cc = a * det_inv;
  const float mid = 0.5f * (a + c);
  const float lambda1 = mid + std::sqrt(std::max(0.1f, mid * mid - det));
  const float lambda2 = mid - std::sqrt(std::max(0.1f, mid * mid - det));
  const float radius = std::ceil(3.0f * std::sqrt(std::max(lambda1, lambda2)));
  const float mx = v.fx * vx / vz + v.cx;
  const float my = v.fy * vy / vz + v.cy;
  // Tile rectangle exactly as the reference's getRect (int conversion truncates toward zero).
  const int x0 = std::min(v.tiles_x, std::max(0, static_cast<int>((mx - radius) / kTile)));
  const int y0 = std::min(v.tiles_y, std::max(0, static_cast<int>((my - radius) / kTile)));
  const int x1 = std::min(v.tiles_x, std::max(0, static_cast<int>((mx + radius + kTile - 1) / kTile)));
  const int y1 = std::min(v.tiles_y, std::max(0, static_cast<int>((my + radius + kTile - 1) / kTile)));
  if ((x1 - x0) * (y1 - y0) == 0) return;

  float dx = px - v.campos[0], dy = py - v.campos[1], dz = pz - v.campos[2];
  const float inv_len = 1.0f / std::sqrt(dx * dx + dy * dy + dz * dz);
  dx *= inv_len; dy *= inv_len; dz *= inv_len;
  const auto rgb = eval_sh_color(degree, g.sh.data() + i * g.sh.cols(), dx, dy, dz);

  const float tau = std::log(255.0f * opacity);  // o·exp(power) ≥ 1/255  ⇔  ½ dᵀ conic d ≤ tau
  s = {mx, my, ca, cb, cc, opacity, rgb[0], rgb[1], rgb[2], vz,
       std::sqrt(2.0f * std::max(tau, 0.0f) * a) + 1.0f, std::sqrt(2.0f * std::max(tau, 0.0f) * c) + 1.0f,
       std::max(tau, 0.0f) * 1.0001f + 1e-6f};
  rect[0] = x0; rect[1] = y0; rect[2] = x1; rect[3] = y1;
  key = std::bit_cast<std::uint32_t>(vz);
}


}  // namespace sd::detail
