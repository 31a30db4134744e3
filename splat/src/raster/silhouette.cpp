// The silhouette's forward and backward passes (see silhouette.h). Phases 1–2 (projection, depth
// order, tile lists) are the rasterizer's own (raster_scratch.h). The backward pass walks each
// tile twice in the tile kernels' registers and arithmetic (raster_kernel.inc: the final
// transmittance, then every blend's partials); the per-pixel Jacobian rows replay the requested
// pixels in scalar code with the reference renderer's arithmetic, which the kernels match to the
// bit, recording the blended Gaussians' α to differentiate them.
#include <sd/core/error.h>
#include <sd/splat/fast_exp.h>
#include <sd/splat/silhouette.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "projection.h"
#include "raster_scratch.h"

namespace sd {

using namespace sd::detail;

ProjectionJacobian projection_jacobian(const Gaussians& g, Eigen::Index i, const Camera& cam, const RasterOptions& o) {
  ProjectionJacobian P = ProjectionJacobian::Zero();
  Eigen::Matrix3d W;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) W(r, c) = cam.R(r, c);
  const Eigen::Vector3d mu = g.means.row(i).transpose().cast<double>();
  const Eigen::Vector3d v = W * mu + cam.t;
  if (!(v.z() > o.near_plane)) return P;
  const double fx = cam.fx, fy = cam.fy, z = v.z();

  // Σ = R S Sᵀ Rᵀ from the normalized quaternion (w, x, y, z) and the scales.
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  const Eigen::Vector3d s(std::exp(double(g.log_scales(i, 0))), std::exp(double(g.log_scales(i, 1))),
                          std::exp(double(g.log_scales(i, 2))));
  const Eigen::Matrix3d M = q.toRotationMatrix() * s.asDiagonal();
  const Eigen::Matrix3d S = M * M.transpose();

  // J with the clamp of tx/tz and ty/tz, and its derivative with respect to the view position.
  const double lxp = 1.3 * (cam.width - cam.cx) / cam.fx, lxn = 1.3 * cam.cx / cam.fx;
  const double lyp = 1.3 * (cam.height - cam.cy) / cam.fy, lyn = 1.3 * cam.cy / cam.fy;
  const double ux = v.x() / z, uy = v.y() / z;
  const bool clamp_x = ux < -lxn || ux > lxp, clamp_y = uy < -lyn || uy > lyp;
  const double cx = std::clamp(ux, -lxn, lxp), cy = std::clamp(uy, -lyn, lyp);
  const double j00 = fx / z, j02 = -fx * cx / z, j11 = fy / z, j12 = -fy * cy / z;
  // ∂j/∂v (rows j00, j02, j11, j12).
  Eigen::Matrix<double, 4, 3> dj = Eigen::Matrix<double, 4, 3>::Zero();
  dj(0, 2) = -fx / (z * z);
  if (clamp_x)
    dj(1, 2) = fx * cx / (z * z);
  else
    dj(1, 0) = -fx / (z * z), dj(1, 2) = 2 * fx * v.x() / (z * z * z);
  dj(2, 2) = -fy / (z * z);
  if (clamp_y)
    dj(3, 2) = fy * cy / (z * z);
  else
    dj(3, 1) = -fy / (z * z), dj(3, 2) = 2 * fy * v.y() / (z * z * z);
  const Eigen::Vector3d w0 = W.row(0).transpose(), w1 = W.row(1).transpose(), w2 = W.row(2).transpose();
  const Eigen::Vector3d t0 = j00 * w0 + j02 * w2, t1 = j11 * w1 + j12 * w2;
  // ∂t0/∂v and ∂t1/∂v (3×3 each).
  const Eigen::Matrix3d dt0 = w0 * dj.row(0) + w2 * dj.row(1), dt1 = w1 * dj.row(2) + w2 * dj.row(3);

  // Σ₂ = (a, b; b, c) + 0.3 I.
  const Eigen::Vector3d St0 = S * t0, St1 = S * t1;
  const double a0 = t0.dot(St0), b = t0.dot(St1), c0 = t1.dot(St1);
  const double a = a0 + 0.3, c = c0 + 0.3, det = a * c - b * b;
  if (det == 0) return P;
  // ∂(a, b, c)/∂v and ∂(a, b, c)/∂Σ (six entries, an off-diagonal one moving both places).
  Eigen::Matrix<double, 3, 3> dabc_dv;
  dabc_dv.row(0) = 2 * St0.transpose() * dt0;
  dabc_dv.row(1) = St1.transpose() * dt0 + St0.transpose() * dt1;
  dabc_dv.row(2) = 2 * St1.transpose() * dt1;
  Eigen::Matrix<double, 3, 6> dabc_dS;
  const int kk[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
  for (int e = 0; e < 6; ++e) {
    const int k = kk[e][0], l = kk[e][1];
    if (k == l) {
      dabc_dS(0, e) = t0(k) * t0(k), dabc_dS(1, e) = t0(k) * t1(k), dabc_dS(2, e) = t1(k) * t1(k);
    } else {
      dabc_dS(0, e) = 2 * t0(k) * t0(l), dabc_dS(1, e) = t0(k) * t1(l) + t0(l) * t1(k),
                 dabc_dS(2, e) = 2 * t1(k) * t1(l);
    }
  }
  // The conic (c, −b, a)/det, and the antialiased opacity o·sqrt(max(2.5e-5, det₀/det)).
  const Eigen::RowVector3d ddet(c, -2 * b, a);  // ∂det/∂(a, b, c)
  Eigen::Matrix3d dconic;                       // rows ca, cb, cc; columns a, b, c
  const Eigen::Vector3d num(c, -b, a);
  const Eigen::Matrix3d dnum = (Eigen::Matrix3d() << 0, 0, 1, 0, -1, 0, 1, 0, 0).finished();
  for (int r = 0; r < 3; ++r) dconic.row(r) = dnum.row(r) / det - num(r) * ddet / (det * det);
  const double opacity = 1 / (1 + std::exp(-double(g.opacity_logits(i))));
  Eigen::RowVector3d dop = Eigen::RowVector3d::Zero();
  if (o.antialiased) {
    const double det0 = a0 * c0 - b * b, r = det0 / det;
    if (r > 0.000025) {
      const Eigen::RowVector3d ddet0(c0, -2 * b, a0);
      dop = opacity * 0.5 / std::sqrt(r) * (ddet0 * det - det0 * ddet) / (det * det);
    }
  }
  Eigen::Matrix<double, 4, 3> rows_abc;  // conic a, b, c and opacity, with respect to (a, b, c)
  rows_abc.topRows(3) = dconic;
  rows_abc.row(3) = dop;

  // Assemble: the mean2D rows depend on v only; the rest through (a, b, c) on v and Σ.
  Eigen::Matrix<double, 6, 3> dv = Eigen::Matrix<double, 6, 3>::Zero();
  dv.row(0) << fx / z, 0, -fx * v.x() / (z * z);
  dv.row(1) << 0, fy / z, -fy * v.y() / (z * z);
  dv.bottomRows(4) = rows_abc * dabc_dv;
  P.leftCols(3) = dv * W;  // v = W μ + t
  P.block<4, 6>(2, 3) = rows_abc * dabc_dS;
  return P;
}

struct SilhouetteRasterizer::Scratch {
  Rasterizer::Scratch r;
  Rasterizer forward;  // alpha(): the vectorised renderer itself (its alpha is the one differentiated)
  RenderResult image;
  std::vector<double> entry_grad;     // 6 per tile-list entry: ∂L/∂(mx, my, ca, cb, cc, o)
  std::vector<double> gaussian_grad;  // their sums per Gaussian
};

SilhouetteRasterizer::SilhouetteRasterizer() : scratch_(std::make_unique<Scratch>()) {}
SilhouetteRasterizer::~SilhouetteRasterizer() = default;

namespace {

inline int ifloor(float x) {
  const int i = static_cast<int>(x);
  return i - (static_cast<float>(i) > x);
}
inline int iceil(float x) {
  const int i = static_cast<int>(x);
  return i + (static_cast<float>(i) < x);
}

// A blend recorded for the backward pass: pixel (in the tile), list position, α, and whether
// o·exp(power) stayed below the 0.99 clamp.
struct Blend {
  std::uint32_t n;
  std::uint16_t pixel;
  bool free;
  float alpha;
};

// One tile front to back, Gaussian by Gaussian over the pixels where o·exp(power) can reach
// 1/255 (the tile kernels' extents and per-row ellipse, with their margins: the pixels skipped
// are those no test could pass), with the reference's per-pixel arithmetic. T (kTile² values)
// receives each pixel's final transmittance; `blends`, when given, every blend in order. A pixel's
// blends depend on that pixel alone: with `active` (kTile² flags), only the pixels flagged are
// replayed (the others keep T = 1 and record nothing).
void replay_tile(int tx, int ty, const View& v, const Splat2D* sorted, const std::uint32_t* list, std::size_t count,
                 float* T, std::vector<Blend>* blends, const bool* active = nullptr) {
  const int x_base = tx * kTile, y_base = ty * kTile;
  const int rows = std::min(kTile, v.H - y_base), cols = std::min(kTile, v.W - x_base);
  bool done[kTile * kTile];
  int row_left[kTile];
  for (int k = 0; k < kTile * kTile; ++k) T[k] = 1.0f, done[k] = active && !active[k];
  int pixels_left = 0;
  for (int r = 0; r < kTile; ++r) {
    row_left[r] = 0;
    for (int c = 0; r < rows && c < cols; ++c) row_left[r] += !done[r * kTile + c];
    pixels_left += row_left[r];
  }
  if (blends) blends->clear();
  for (std::size_t n = 0; n < count && pixels_left > 0; ++n) {
    if (n + 16 < count) __builtin_prefetch(&sorted[list[n + 16]]);  // depth order is scattered in memory
    const Splat2D& s = sorted[list[n]];
    const int r0 = std::max(0, ifloor(s.my - s.ey) - y_base), r1 = std::min(rows - 1, iceil(s.my + s.ey) - y_base);
    const int c0 = std::max(0, ifloor(s.mx - s.ex) - x_base), c1 = std::min(cols - 1, iceil(s.mx + s.ex) - x_base);
    if (r0 > r1 || c0 > c1) continue;
    const float inv_a = 1.0f / s.ca;
    for (int r = r0; r <= r1; ++r) {
      if (row_left[r] == 0) continue;
      const float dy = s.my - static_cast<float>(y_base + r);
      const float ccdy2 = s.cc * dy * dy;
      const float disc = s.cb * s.cb * dy * dy - s.ca * (ccdy2 - 2.0f * s.tau);
      if (disc < 0.0f) continue;
      const float root = std::sqrt(disc);
      const int rc0 = std::max(c0, ifloor(s.mx - (-s.cb * dy + root) * inv_a) - 1 - x_base);
      const int rc1 = std::min(c1, iceil(s.mx - (-s.cb * dy - root) * inv_a) + 1 - x_base);
      for (int c = rc0; c <= rc1; ++c) {
        const int k = r * kTile + c;
        if (done[k]) continue;
        const float dx = s.mx - static_cast<float>(x_base + c);
        const float power = -0.5f * (s.ca * dx * dx + ccdy2) - s.cb * dx * dy;
        if (power > 0.0f) continue;
        const float raw = s.opacity * fast_exp(power);
        const float alpha = std::min(0.99f, raw);
        if (alpha < 1.0f / 255.0f) continue;
        const float test_T = T[k] * (1.0f - alpha);
        if (test_T < 0.0001f) {
          done[k] = true;
          --row_left[r], --pixels_left;
          continue;
        }
        if (blends)
          blends->push_back({static_cast<std::uint32_t>(n), static_cast<std::uint16_t>(k), raw < 0.99f, alpha});
        T[k] = test_T;
      }
    }
  }
}

// Adds g·∂α_p/∂(mx, my, ca, cb, cc, o) of one blend (α_i = a at pixel (px, py), T the pixel's
// final transmittance) to d: ∂α_p/∂a_i = T/(1 − a_i); ∂a_i/∂power = a_i, ∂a_i/∂o = a_i/o.
void blend_partials(const Splat2D& q, float a, float T, int px, int py, double g, double* d) {
  const double w = g * double(T) / (1.0 - double(a)) * double(a);
  const double dx = double(q.mx) - px, dy = double(q.my) - py;
  d[0] -= w * (q.ca * dx + q.cb * dy);
  d[1] -= w * (q.cc * dy + q.cb * dx);
  d[2] -= w * 0.5 * dx * dx;
  d[3] -= w * dx * dy;
  d[4] -= w * 0.5 * dy * dy;
  d[5] += w / double(q.opacity);
}

// Runs f in an arena of o.threads threads (all when 0), kept in the scratch between calls.
template <class F>
void with_threads(Rasterizer::Scratch& sc, const RasterOptions& o, F&& f) {
  if (o.threads <= 0) return f();
  if (!sc.arena || sc.arena_threads != o.threads) {
    sc.arena.emplace(o.threads);
    sc.arena_threads = o.threads;
  }
  sc.arena->execute(f);
}

}  // namespace

void SilhouetteRasterizer::alpha(const Gaussians& g, const Camera& cam, const RasterOptions& o,
                                 std::vector<float>& alpha) {
  // The forward pass is render()'s: the same tiles, sorting and cut-offs by construction, and its
  // vectorised kernels (the Gaussian-major replay below is what the backward passes need).
  scratch_->forward.render(g, cam, o, scratch_->image);
  alpha.swap(scratch_->image.alpha);
}

void SilhouetteRasterizer::backward(const Gaussians& g, const Camera& cam, const RasterOptions& o,
                                    const std::vector<float>& dL_dalpha, SilhouetteGradients& out,
                                    std::vector<float>* alpha_out) {
  const View v = make_view(cam);
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  if (dL_dalpha.size() != P)
    throw InvalidInput("silhouette backward: " + std::to_string(dL_dalpha.size()) + " alpha gradients for a " +
                       std::to_string(v.W) + "×" + std::to_string(v.H) + " camera");
  Rasterizer::Scratch& sc = scratch_->r;
  with_threads(sc, o, [&] { backward_impl(g, cam, v, o, dL_dalpha, out, alpha_out); });
}

void SilhouetteRasterizer::backward_impl(const Gaussians& g, const Camera& cam, const detail::View& v,
                                         const RasterOptions& o, const std::vector<float>& dL_dalpha,
                                         SilhouetteGradients& out, std::vector<float>* alpha_out) {
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  RenderStats stats;
  Rasterizer::Scratch& sc = scratch_->r;
  sc.want_slots = true;  // eg in Gaussian order: each Gaussian's entries side by side, in list order
  prepare_tiles(g, v, o, sc, stats);
  std::vector<double>& eg = scratch_->entry_grad;
  eg.assign(6 * sc.lists.size(), 0.0);
  if (alpha_out) alpha_out->assign(P, 0.0f);
  const int ntiles = v.tiles_x * v.tiles_y;
  // Per tile, in registers (raster_kernel.inc): the forward walk for the final transmittance,
  // then the same walk again gathering each entry's partials (blend_partials' formulas, summed
  // per lane as six sums and combined once per entry).
  const BackwardTileFn kernel = select_backward_kernel(o.simd);
  tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1), [&](const tbb::blocked_range<int>& range) {
    for (int t = range.begin(); t != range.end(); ++t) {
      const std::size_t b = sc.offsets[static_cast<std::size_t>(t) * sc.bchunks],
                        e = sc.offsets[static_cast<std::size_t>(t + 1) * sc.bchunks];
      kernel(t % v.tiles_x, t / v.tiles_x, v, sc.sorted.data(), sc.lists.data() + b, e - b, sc.slot_of.data() + b,
             dL_dalpha.data(), eg.data(), alpha_out ? alpha_out->data() : nullptr);
    }
  });
  // Per Gaussian: its entries' sums in list order (its slots are its tiles in order), so any
  // thread count gives the same sums; then through its projection, in index order. (One pass in
  // depth order, the projection beside each sum, was slower: 690 → 775 ms at 1M Gaussians, its
  // reads of the scene scattered.)
  const Eigen::Index N = g.size();
  std::vector<double>& g2d = scratch_->gaussian_grad;
  g2d.assign(6 * static_cast<std::size_t>(N), 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sc.sorted.size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k != r.end(); ++k) {
                        double* gk = &g2d[6 * static_cast<std::size_t>(sc.order[k])];
                        for (std::uint32_t x = sc.kstart[k]; x < sc.kstart[k + 1]; ++x)
                          for (int c = 0; c < 6; ++c) gk[c] += eg[6 * static_cast<std::size_t>(x) + c];
                      }
                    });
  out.mean.setZero(N, 3);
  out.cov.setZero(N, 6);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, N, 1024), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      const Eigen::Map<const Eigen::Matrix<double, 1, 6>> gi(&g2d[6 * static_cast<std::size_t>(i)]);
      if (gi.isZero(0)) continue;
      const Eigen::Matrix<double, 1, 9> d = gi * projection_jacobian(g, i, cam, o);
      out.mean.row(i) = d.leftCols(3);
      out.cov.row(i) = d.rightCols(6);
    }
  });
}

void SilhouetteRasterizer::pixel_jacobians(const Gaussians& g, const Camera& cam, const RasterOptions& o,
                                           const std::vector<std::uint32_t>& pixels, PixelJacobians& out,
                                           double min_weight) {
  const View v = make_view(cam);
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  for (std::uint32_t p : pixels)
    if (p >= P)
      throw InvalidInput("silhouette Jacobian: pixel " + std::to_string(p) + " outside the " + std::to_string(v.W) +
                         "×" + std::to_string(v.H) + " image");
  Rasterizer::Scratch& sc = scratch_->r;
  const int ntiles = v.tiles_x * v.tiles_y;
  // The requests of each tile (request index, pixel within the tile).
  std::vector<std::vector<std::pair<std::size_t, int>>> asked(static_cast<std::size_t>(ntiles));
  for (std::size_t k = 0; k < pixels.size(); ++k) {
    const int px = static_cast<int>(pixels[k] % static_cast<std::uint32_t>(v.W)),
              py = static_cast<int>(pixels[k] / static_cast<std::uint32_t>(v.W));
    asked[static_cast<std::size_t>((py / kTile) * v.tiles_x + px / kTile)].emplace_back(
        k, (py % kTile) * kTile + px % kTile);
  }
  // Per request, its entries, gathered per tile and then laid out in request order.
  std::vector<std::vector<std::pair<std::uint32_t, std::array<double, 6>>>> rows(pixels.size());
  out.pixels = pixels;
  out.alpha.assign(pixels.size(), 0.0f);
  with_threads(sc, o, [&] {
    RenderStats stats;
    sc.want_slots = false;
    prepare_tiles(g, v, o, sc, stats);
    tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1), [&](const tbb::blocked_range<int>& range) {
      std::vector<Blend> blends;
      for (int t = range.begin(); t != range.end(); ++t) {
        const auto& here = asked[static_cast<std::size_t>(t)];
        if (here.empty()) continue;
        const std::size_t b = sc.offsets[static_cast<std::size_t>(t) * sc.bchunks],
                          e = sc.offsets[static_cast<std::size_t>(t + 1) * sc.bchunks];
        const int tx = t % v.tiles_x, ty = t / v.tiles_x;
        int want[kTile * kTile];  // the pixel's first request here, then chained by `next`
        std::fill(want, want + kTile * kTile, -1);
        std::vector<int> next(here.size(), -1);
        bool active[kTile * kTile];
        for (int k = 0; k < kTile * kTile; ++k) active[k] = false;
        for (std::size_t r = here.size(); r-- > 0;) {
          next[r] = want[here[r].second];
          want[here[r].second] = static_cast<int>(r);
          active[here[r].second] = true;
        }
        float T[kTile * kTile];
        replay_tile(tx, ty, v, sc.sorted.data(), sc.lists.data() + b, e - b, T, &blends, active);
        for (const auto& [request, pixel] : here) out.alpha[request] = 1.0f - T[pixel];
        for (const Blend& k : blends) {
          if (!k.free || want[k.pixel] < 0) continue;
          if (min_weight > 0 && double(T[k.pixel]) / (1.0 - double(k.alpha)) * double(k.alpha) < min_weight) continue;
          const Splat2D& q = sc.sorted[sc.lists[b + k.n]];
          std::array<double, 6> d{};
          blend_partials(q, k.alpha, T[k.pixel], tx * kTile + k.pixel % kTile, ty * kTile + k.pixel / kTile, 1.0,
                         d.data());
          for (int r = want[k.pixel]; r >= 0;
               r = next[static_cast<std::size_t>(r)])  // (a pixel asked twice: under each request)
            rows[here[static_cast<std::size_t>(r)].first].emplace_back(sc.order[sc.lists[b + k.n]], d);
        }
      }
    });
  });
  out.start.assign(1, 0);
  out.gaussian.clear();
  out.d.clear();
  for (const auto& r : rows) {
    for (const auto& [i, d] : r) out.gaussian.push_back(i), out.d.push_back(d);
    out.start.push_back(out.gaussian.size());
  }
}

}  // namespace sd
