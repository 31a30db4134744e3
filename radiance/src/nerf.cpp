// The NerfModel: its box and unit cube, occupancy, marching rays and rendering views.
#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/volume.h>
#include <sd/radiance/warp.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "ray_batch.h"

namespace sd {

namespace fs = std::filesystem;

NerfModel::NerfModel(const FieldConfig& field, const OccupancyOptions& occ, const std::array<float, 3>& lo,
                     const std::array<float, 3>& hi, int march_steps, std::uint64_t seed, bool outer)
    : field_(std::make_unique<RadianceField>(field, seed)),
      occupancy_(occ),
      lo_(lo),
      hi_(hi),
      march_steps_(march_steps),
      outer_(outer) {
  if (march_steps < 8 || march_steps > 16384)
    throw InvalidInput("march steps must be in 8..16384, not " + std::to_string(march_steps));
  for (int k = 0; k < 3; ++k)
    if (!(hi[static_cast<std::size_t>(k)] > lo[static_cast<std::size_t>(k)]))
      throw InvalidInput("the scene box is empty");
  const int r = occupancy_.resolution();
  cell_scale_.assign(static_cast<std::size_t>(r) * r * r, 1.0f);
  if (outer_) {
    // At a cell centre of contracted coordinate m = ‖y‖∞ > 1 the world point is at 1/(2 − m) half-
    // sizes, where steps are that squared times the box's.
    std::vector<float> per(static_cast<std::size_t>(r));
    for (int i = 0; i < r; ++i) {
      const double y = std::abs(((i + 0.5) / r - 0.5) * 4);
      per[static_cast<std::size_t>(i)] = static_cast<float>(y <= 1 ? 1.0 : std::min<double>(kOuterReach, 1 / (2 - y)));
    }
    for (int k = 0; k < r; ++k)
      for (int j = 0; j < r; ++j)
        for (int i = 0; i < r; ++i) {
          const float m = std::max(
              {per[static_cast<std::size_t>(i)], per[static_cast<std::size_t>(j)], per[static_cast<std::size_t>(k)]});
          cell_scale_[(static_cast<std::size_t>(k) * r + j) * r + i] = m * m;
        }
  }
}

// Densities are per unit-cube length (as in Instant-NGP's unit cube), so a scene trains the same
// at any scale: dt is the step in unit-cube units, t the world distance.
float NerfModel::unit_step() const {
  return std::sqrt(3.0f) / static_cast<float>(march_steps_) / (outer_ ? 2.0f : 1.0f);
}

void NerfModel::to_unit(const float p[3], float u[3]) const {
  if (!outer_) {
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(k);
      u[k] = std::clamp((p[k] - lo_[a]) / (hi_[a] - lo_[a]), 0.0f, 1.0f);
    }
    return;
  }
  float y[3], m = 0;
  for (int k = 0; k < 3; ++k) {
    const auto a = static_cast<std::size_t>(k);
    y[k] = (2 * p[k] - lo_[a] - hi_[a]) / (hi_[a] - lo_[a]);
    m = std::max(m, std::abs(y[k]));
  }
  const float f = m <= 1 ? 1.0f : (2 - 1 / m) / m;
  for (int k = 0; k < 3; ++k) u[k] = std::clamp(y[k] * f * 0.25f + 0.5f, 0.0f, 1.0f);
}

void NerfModel::unit_frame(Eigen::Vector3d& lo, Eigen::Vector3d& ext) const {
  for (int k = 0; k < 3; ++k) {
    const auto a = static_cast<std::size_t>(k);
    const double l = lo_[a], e = double(hi_[a]) - lo_[a];
    lo(k) = outer_ ? l - 0.5 * e : l, ext(k) = outer_ ? 2 * e : e;
  }
}

bool NerfModel::in_box(const float u[3]) const {
  if (!outer_) return true;
  for (int k = 0; k < 3; ++k)
    if (u[k] < 0.25f || u[k] > 0.75f) return false;
  return true;
}

void NerfModel::update_occupancy(double fraction, std::uint64_t seed, int threads) {
  occupancy_.update(*field_, unit_step() * density_scale_, fraction, seed, threads,
                    outer_ ? cell_scale_.data() : nullptr);
}

int NerfModel::march(const float o[3], const float d[3], float jitter, int max_samples, float* x, float* t, float* dt,
                     const OccupancyGrid* occupancy) const {
  const OccupancyGrid& occ = occupancy ? *occupancy : occupancy_;
  if (occ.resolution() != occupancy_.resolution())
    throw InvalidInput("march: the occupancy grid does not match the model's");
  float ext[3];
  for (int k = 0; k < 3; ++k) ext[k] = hi_[static_cast<std::size_t>(k)] - lo_[static_cast<std::size_t>(k)];
  const float step = std::sqrt(ext[0] * ext[0] + ext[1] * ext[1] + ext[2] * ext[2]) / static_cast<float>(march_steps_);
  const float du = unit_step();
  int n = 0;
  if (!outer_) {
    float t0, t1;
    if (!clip_ray_box(o, d, lo_.data(), hi_.data(), t0, t1)) return 0;
    for (float s = t0 + jitter * step; s < t1 && n < max_samples; s += step) {
      float u[3];
      for (int k = 0; k < 3; ++k)
        u[k] = std::clamp((o[k] + s * d[k] - lo_[static_cast<std::size_t>(k)]) / ext[k], 0.0f, 1.0f);
      if (!occ.occupied(u)) continue;
      for (int k = 0; k < 3; ++k) x[3 * n + k] = u[k];
      t[n] = s, dt[n] = du * density_scale_;
      ++n;
    }
    return n;
  }
  // Outer region: from the camera out to kOuterReach half-sizes, steps growing as ‖y‖∞² outside.
  float lo[3], hi[3];
  for (int k = 0; k < 3; ++k) {
    const float c = 0.5f * (lo_[static_cast<std::size_t>(k)] + hi_[static_cast<std::size_t>(k)]);
    lo[k] = c - 0.5f * kOuterReach * ext[k], hi[k] = c + 0.5f * kOuterReach * ext[k];
  }
  float t0, t1;
  if (!clip_ray_box(o, d, lo, hi, t0, t1)) return 0;
  // Box coordinates y of the point at distance s, and ‖y‖∞; the contraction and the step both use them.
  auto box_coords = [&](float s, float y[3]) {
    float m = 0;
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(k);
      y[k] = (2 * (o[k] + s * d[k]) - lo_[a] - hi_[a]) / ext[k];
      m = std::max(m, std::abs(y[k]));
    }
    return m;
  };
  float y[3];
  const float m0 = box_coords(t0, y);
  for (float s = t0 + jitter * step * (m0 <= 1 ? 1.0f : m0 * m0); s < t1 && n < max_samples;) {
    const float m = box_coords(s, y);
    const float sc = m <= 1 ? 1.0f : m * m;
    float u[3];
    const float f = m <= 1 ? 1.0f : (2 - 1 / m) / m;  // as to_unit
    for (int k = 0; k < 3; ++k) u[k] = std::clamp(y[k] * f * 0.25f + 0.5f, 0.0f, 1.0f);
    if (occ.occupied(u)) {
      for (int k = 0; k < 3; ++k) x[3 * n + k] = u[k];
      t[n] = s, dt[n] = du * sc * density_scale_;
      ++n;
    }
    s += step * sc;
  }
  return n;
}

NerfModel::Render NerfModel::render(const Camera& cam, const std::array<float, 3>& bg, int threads,
                                    const FieldWarp* warp, const OccupancyGrid* occupancy) const {
  Render r;
  r.rgb = Image(cam.width, cam.height, 3);
  r.alpha.assign(static_cast<std::size_t>(cam.width) * cam.height, 0.0f);
  r.depth.assign(r.alpha.size(), 0.0f);
  std::atomic<std::size_t> total{0};
  const int cap = std::max(8, (outer_ ? 4 : 2) * march_steps_);
  (void)threads;
  Eigen::Vector3d frame_lo, frame_ext;
  unit_frame(frame_lo, frame_ext);
  tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, 4), [&](const tbb::blocked_range<int>& rows) {
    RadianceField::Batch batch;
    detail::RayBatch rays;
    std::vector<float> sigma, rgb;
    std::vector<std::uint8_t> empty;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      rays.clear();
      for (int px = 0; px < cam.width; ++px) {
        float o[3], d[3];
        camera_ray(cam, px, y, o, d);
        rays.add(*this, o, d, 0.5f, cap, occupancy);
      }
      const std::size_t ns = rays.samples();
      sigma.resize(ns), rgb.resize(3 * ns);
      // The edited field: each sample at its canonical position, with its direction turned back.
      empty.assign(warp ? ns : 0, 0);
      if (warp)
        for (std::size_t s = 0; s < ns; ++s) {
          // (With the outer region only samples in the scene box are edited: edits stay inside it.)
          float* u = rays.x.data() + 3 * s;
          if (outer_ && !in_box(u)) continue;
          Eigen::Vector3d p;
          for (int k = 0; k < 3; ++k) p(k) = frame_lo(k) + double(u[k]) * frame_ext(k);
          const FieldWarp::Pulled q = warp->pull(p);
          if (q.empty) empty[s] = 1;
          if (!q.moved || q.empty) continue;
          for (int k = 0; k < 3; ++k)
            u[k] = static_cast<float>(std::clamp((q.x(k) - frame_lo(k)) / frame_ext(k), 0.0, 1.0));
          float* dir = rays.dirs.data() + 3 * s;
          const Eigen::Vector3d turned = (q.Rt * Eigen::Vector3d(dir[0], dir[1], dir[2])).normalized();
          for (int k = 0; k < 3; ++k) dir[k] = static_cast<float>(turned(k));
        }
      if (ns) field_->forward(rays.x.data(), rays.dirs.data(), ns, sigma.data(), rgb.data(), batch, 1);
      for (std::size_t s = 0; s < empty.size(); ++s)
        if (empty[s]) sigma[s] = 0;
      for (int px = 0; px < cam.width; ++px) {
        const int a = rays.start[static_cast<std::size_t>(px)], n = rays.start[static_cast<std::size_t>(px) + 1] - a;
        const Composite c =
            composite(sigma.data() + a, rgb.data() + 3 * a, rays.t.data() + a, rays.dt.data() + a, n, bg);
        for (int k = 0; k < 3; ++k) r.rgb.at(px, y, k) = c.rgb[static_cast<std::size_t>(k)];
        r.alpha[static_cast<std::size_t>(y) * cam.width + px] = c.opacity;
        r.depth[static_cast<std::size_t>(y) * cam.width + px] = c.depth;
      }
      total += ns;
    }
  });
  r.samples = total.load();
  return r;
}

}  // namespace sd
