// The one Gaussian transport loop (transport_gaussians, and the range form CageDeformer's chunks
// use), the one-shot deformation (the exact Jacobian through CageDeformer, the sampled one
// streamed here) and the bookkeeping they share (deform_internal.h).
#include <sd/core/coords/binding.h>
#include <sd/core/coords/check.h>
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/deform.h>
#include <sd/splat/transport.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "deform_internal.h"

namespace sd {
namespace {

// Figures of the Gaussians one task moved, merged under a lock.
struct MoveStats {
  std::size_t moved = 0, inverted = 0, inside = 0;
  double det_min = 1e300, det_max = -1e300, disp_max = 0, disp_sum = 0;
  void add(const Eigen::Matrix3d& J, const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
    const double d = J.determinant();
    ++moved;
    inverted += !(d > 0);
    det_min = std::min(det_min, d), det_max = std::max(det_max, d);
    const double m = (to - from).norm();
    disp_max = std::max(disp_max, m);
    disp_sum += m;
  }
  void merge(const MoveStats& o) {
    moved += o.moved, inverted += o.inverted, inside += o.inside;
    det_min = std::min(det_min, o.det_min), det_max = std::max(det_max, o.det_max);
    disp_max = std::max(disp_max, o.disp_max), disp_sum += o.disp_sum;
  }
  // Adds the figures of `n` Gaussians handled (`inside` of them in the map's domain) to `st`:
  // counts by outside mode, moved statistics (the mean over every call's moved Gaussians),
  // inverted.
  void into(DeformStats& st, std::size_t n, Outside outside) const {
    st.gaussians += n;
    st.inside += inside;
    if (outside == Outside::Keep) st.outside_kept += n - inside;
    if (outside == Outside::Deform) st.outside_deformed += n - inside;
    if (moved) {
      const std::size_t before = st.moved;
      st.det_min = before == 0 ? det_min : std::min(st.det_min, det_min);
      st.det_max = before == 0 ? det_max : std::max(st.det_max, det_max);
      st.displacement_mean =
          (st.displacement_mean * static_cast<double>(before) + disp_sum) / static_cast<double>(before + moved);
      st.displacement_max = std::max(st.displacement_max, disp_max);
      st.moved += moved;
    }
    st.inverted += inverted;
  }
};

}  // namespace

namespace detail {

void transport_range(Gaussians& g, std::size_t first, std::size_t count, std::size_t total,
                     const std::function<BatchCentreMap()>& map_for_task, const TransportOptions& o,
                     std::vector<char>& keep, DeformStats& st, const Gaussians* from) {
  const Gaussians& src = from ? *from : g;
  MoveStats all;
  std::mutex lock, progress_lock;
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(first, first + count, std::max<std::size_t>(o.grain, 1)),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      const BatchCentreMap map = map_for_task();
                      MoveStats ms;
                      // A batch of consecutive Gaussians mapped, then those that move moved together (transport_batch).
                      constexpr std::size_t kBatch = 32;
                      Eigen::Index idx[kBatch], moving[kBatch];
                      Eigen::Vector3d xs[kBatch], ys[kBatch], my[kBatch];
                      Eigen::Matrix3d js[kBatch], mj[kBatch];
                      char inside[kBatch];
                      for (std::size_t t0 = r.begin(); t0 < r.end(); t0 += kBatch) {
                        const std::size_t n = std::min(kBatch, r.end() - t0);
                        for (std::size_t k = 0; k < n; ++k) {
                          idx[k] = static_cast<Eigen::Index>(t0 + k);
                          xs[k] = src.means.row(idx[k]).cast<double>().transpose();
                        }
                        map(idx, n, xs, ys, js, inside);
                        std::size_t m = 0;
                        for (std::size_t k = 0; k < n; ++k) {
                          ms.inside += inside[k] != 0;
                          if (!inside[k] && o.outside != Outside::Deform) {
                            if (o.outside == Outside::Drop) keep[t0 + k] = 0;
                            if (from && o.outside == Outside::Keep) {  // kept as it was: copied
                              const Eigen::Index i = idx[k];
                              g.means.row(i) = src.means.row(i), g.rotations.row(i) = src.rotations.row(i);
                              g.log_scales.row(i) = src.log_scales.row(i);
                              if (g.sh.cols()) g.sh.row(i) = src.sh.row(i);
                            }
                            continue;
                          }
                          ms.add(js[k], xs[k], ys[k]);
                          ++m;
                        }
                        if (m == n) {  // every Gaussian of the batch moves (the usual case): the map's arrays
                          transport_batch(src, g, idx, n, ys, js);
                          continue;
                        }
                        m = 0;
                        for (std::size_t k = 0; k < n; ++k)
                          if (inside[k] || o.outside == Outside::Deform)
                            moving[m] = idx[k], my[m] = ys[k], mj[m] = js[k], ++m;
                        transport_batch(src, g, moving, m, my, mj);
                      }
                      {
                        const std::lock_guard<std::mutex> guard(lock);
                        all.merge(ms);
                      }
                      const std::size_t now = done.fetch_add(r.size()) + r.size();
                      if (o.progress) {
                        std::unique_lock<std::mutex> report(progress_lock, std::try_to_lock);
                        if (report.owns_lock()) o.progress(first + now, total);
                      }
                    });
  if (o.progress) o.progress(first + count, total);
  all.into(st, count, o.outside);
}

std::function<BatchCentreMap()> one_at_a_time(const std::function<CentreMap()>& map_for_task) {
  return [map_for_task] {
    return BatchCentreMap([map = map_for_task()](const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* x,
                                                 Eigen::Vector3d* y, Eigen::Matrix3d* J, char* inside) {
      for (std::size_t k = 0; k < n; ++k) inside[k] = map(idx[k], x[k], y[k], J[k]) ? 1 : 0;
    });
  };
}

void transport_range(Gaussians& g, std::size_t first, std::size_t count, std::size_t total,
                     const std::function<CentreMap()>& map_for_task, const TransportOptions& o, std::vector<char>& keep,
                     DeformStats& st) {
  transport_range(g, first, count, total, one_at_a_time(map_for_task), o, keep, st);
}

void count_and_drop(Gaussians& g, const std::vector<char>& keep, DeformStats& st) {
  std::size_t dropped = 0;
  for (char k : keep) dropped += !k;
  st.dropped = dropped;
  if (dropped) g.filter(std::vector<bool>(keep.begin(), keep.end()));
}

std::uint64_t gaussians_fingerprint(const Gaussians& g) {
  const std::uint64_t n = static_cast<std::uint64_t>(g.size());
  return fingerprint(g.means.data(), sizeof(float) * static_cast<std::size_t>(g.means.size()),
                     fingerprint(&n, sizeof n));
}

std::uint64_t centres_check(const Gaussians& g) {
  // Per 64 KiB block: each 8-byte word mixed in (multiply, rotate), four words in flight; the
  // blocks' hashes combined in order, so the value does not depend on the threads.
  const auto* bytes = reinterpret_cast<const unsigned char*>(g.means.data());
  const std::size_t total = sizeof(float) * static_cast<std::size_t>(g.means.size());
  constexpr std::size_t kBlock = 1 << 16;
  const std::size_t blocks = (total + kBlock - 1) / kBlock;
  std::vector<std::uint64_t> h(blocks);
  auto mix = [](std::uint64_t a, std::uint64_t w) {
    a ^= w * 0x9E3779B97F4A7C15ull;
    return ((a << 27) | (a >> 37)) * 0xC2B2AE3D27D4EB4Full;
  };
  tbb::parallel_for(std::size_t(0), blocks, [&](std::size_t b) {
    const std::size_t first = b * kBlock, size = std::min(kBlock, total - first);
    std::uint64_t lane[4] = {1, 2, 3, 4};
    std::size_t k = 0;
    for (; k + 32 <= size; k += 32)
      for (int l = 0; l < 4; ++l) {
        std::uint64_t w;
        std::memcpy(&w, bytes + first + k + 8 * static_cast<std::size_t>(l), 8);
        lane[l] = mix(lane[l], w);
      }
    for (; k < size; ++k) lane[0] = mix(lane[0], bytes[first + k]);
    h[b] = mix(mix(lane[0], lane[1]), mix(lane[2], lane[3]));
  });
  std::uint64_t all = static_cast<std::uint64_t>(g.size());
  for (const std::uint64_t v : h) all = mix(all, v);
  return all;
}

BindingKey binding_key(const Gaussians& g, const Mesh& cage, Coords coords) {
  const std::uint64_t basis = static_cast<std::uint64_t>(cage.V.rows() + (coords == Coords::Green ? cage.F.rows() : 0));
  const std::uint64_t kind = coords == Coords::Green ? 2 : 1;
  return {static_cast<std::uint64_t>(g.size()), basis, gaussians_fingerprint(g),
          fingerprint(&kind, sizeof kind, cage_fingerprint(cage))};
}

Eigen::MatrixX3d basis_displacement(const Mesh& cage, const Mesh& target, Coords coords) {
  if (coords == Coords::Mvc) return target.V - cage.V;
  const Eigen::Index nv = cage.V.rows(), nf = cage.F.rows();
  Eigen::MatrixX3d d(nv + nf, 3);
  d.topRows(nv) = target.V - cage.V;
  const Eigen::VectorXd s = GreenEvaluator::stretch(cage, target);
  d.bottomRows(nf) =
      (GreenEvaluator::normals(target).array().colwise() * s.array()).matrix() - GreenEvaluator::normals(cage);
  return d;
}

}  // namespace detail

namespace {

// The sampled Jacobian: J·(R e_k) by central differences along each Gaussian's axes, streaming.
DeformStats deform_sampled(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.coords == Coords::Green && o.outside == Outside::Deform)
    throw InvalidInput("Green coordinates are defined inside the cage only: use outside keep or drop with them");
  std::optional<MvcEvaluator> mvc;
  std::optional<GreenEvaluator> green;
  if (o.coords == Coords::Mvc)
    mvc.emplace(cage, o.cage_name);
  else
    green.emplace(cage, o.cage_name);
  check_cage_target(cage, target, o.cage_name, o.target_name);
  if (!(o.axis_step > 0)) throw InvalidInput("deform_gaussians: axis_step must be positive");
  const Eigen::MatrixX3d delta = detail::basis_displacement(cage, target, o.coords);
  const double cage_size = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  const std::size_t n = static_cast<std::size_t>(g.size());
  const Eigen::Index nb = delta.rows();
  // Each task's map holds its evaluator scratch and weight vectors.
  const auto map_for_task = [&]() -> CentreMap {
    struct Scratch {
      MvcEvaluator::Scratch s;
      GreenEvaluator::Scratch gs;
      Eigen::VectorXd w0, wp, wm;
    };
    auto sc = std::make_shared<Scratch>();
    sc->w0.resize(nb), sc->wp.resize(nb), sc->wm.resize(nb);
    return [&, sc](Eigen::Index i, const Eigen::Vector3d& mu, Eigen::Vector3d& mu2, Eigen::Matrix3d& J) {
      // The coordinates at x (φ then ψ for Green); returns the inside test.
      auto coords = [&](const Eigen::Vector3d& x, Eigen::VectorXd& w) {
        return mvc ? mvc->evaluate(x, w.data(), nullptr, sc->s, true)
                   : green->evaluate(x, w.data(), w.data() + cage.V.rows(), sc->gs);
      };
      const bool inside = coords(mu, sc->w0) >= 0.5;
      if (!inside && o.outside != Outside::Deform) return false;
      Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
      const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
      // Displacement form: an unchanged cage leaves the Gaussian exactly where it is.
      mu2 = mu + (sc->w0.transpose() * delta).transpose();
      // J·(R e_k) by central differences along axis k, offset axis_step·σ_k (along an axis of
      // zero scale, a log-scale of −inf, the largest axis's offset, or 10⁻⁶ of the cage's size
      // for a point: any offset gives the map's derivative there, a zero one gave 0/0).
      const double largest = std::exp(static_cast<double>(g.log_scales.row(i).maxCoeff()));
      Eigen::Matrix3d JR;
      for (int k = 0; k < 3; ++k) {
        double sigma = std::exp(static_cast<double>(g.log_scales(i, k)));
        if (!(sigma > 0)) sigma = largest > 0 ? largest : 1e-6 * cage_size;
        const double h = o.axis_step * sigma;
        const Eigen::Vector3d a = h * R.col(k);
        coords(mu + a, sc->wp);
        coords(mu - a, sc->wm);
        JR.col(k) = R.col(k) + ((sc->wp - sc->wm).transpose() * delta).transpose() / (2 * h);
      }
      J = JR * R.transpose();
      return inside;
    };
  };
  TransportOptions to;
  to.outside = o.outside;
  to.grain = 32;
  to.progress = o.progress;
  std::vector<char> keep(n, 1);
  DeformStats st;
  detail::transport_range(g, 0, n, n, map_for_task, to, keep, st);
  detail::count_and_drop(g, keep, st);
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace

DeformStats transport_gaussians(Gaussians& g, const std::function<CentreMap()>& map_for_task,
                                const TransportOptions& o) {
  return transport_gaussians(g, detail::one_at_a_time(map_for_task), o);
}

DeformStats transport_gaussians(Gaussians& g, const std::function<BatchCentreMap()>& map_for_task,
                                const TransportOptions& o) {
  const std::size_t n = static_cast<std::size_t>(g.size());
  std::vector<char> keep(n, 1);
  DeformStats st;
  detail::transport_range(g, 0, n, n, map_for_task, o, keep, st);
  detail::count_and_drop(g, keep, st);
  return st;
}

DeformStats deform_gaussians(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& o) {
  if (o.jacobian == JacobianMode::Sampled) return deform_sampled(g, cage, target, o);
  const auto t0 = std::chrono::steady_clock::now();
  CageDeformerOptions co;
  co.coords = o.coords;
  co.outside = o.outside;
  co.memory_limit = o.memory_limit;
  co.bind_cache = o.bind_cache;
  co.binding = o.binding;
  co.grid = o.grid;
  co.cage_name = o.cage_name;
  co.progress = o.progress;
  CageDeformer d(cage, co);
  d.check_target(target, o.target_name);
  const BindStats& b = d.bind(g);
  DeformStats st = d.deform(target, g, o.target_name);
  st.bind_seconds += b.seconds;
  st.cache_read = st.cache_read || b.cache_read;
  st.cache_written = st.cache_written || b.cache_written;
  st.grid = b.grid;
  st.grid_stats = b.grid_stats;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace sd
