#include <sd/core/error.h>
#include <sd/core/implicit.h>
#include <sd/core/proxy.h>
#include <sd/core/spatial.h>
#include <sd/splat/splat_proxy.h>

#include <Eigen/Geometry>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace sd {

namespace {

struct Ellipsoid {
  Eigen::Vector3d mu;
  Eigen::Matrix3d A;     ///< maps x − μ to the unit-sphere frame: diag(1/a) Rᵀ
  Eigen::Vector3d box;   ///< axis-aligned half extent of the ellipsoid and the centre ball
  Eigen::Vector3d half;  ///< the same grown by ε (the reach of this Gaussian's field)
};

// Rotation and kσ semi-axes of Gaussian i in double.
void axes(const Gaussians& g, Eigen::Index i, double k, Eigen::Matrix3d& R, Eigen::Vector3d& a) {
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  R = q.toRotationMatrix();
  for (int j = 0; j < 3; ++j) a(j) = k * std::exp(static_cast<double>(g.log_scales(i, j)));
}

std::vector<char> selection(const Gaussians& g, const SplatProxyOptions& o, SplatProxyStats* st, double& diag) {
  if (!(o.k > 0) || !(o.resolution >= 8) || !(o.max_extent > 0))
    throw InvalidInput("splat_proxy: k, resolution (>= 8) and max_extent must be positive");
  const Eigen::Index n = g.size();
  std::vector<char> sel(n, 0);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  std::size_t below = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (sigmoid(g.opacity_logits(i)) < o.min_opacity) {
      ++below;
      continue;
    }
    sel[i] = 1;
    const Eigen::Vector3d p = g.means.row(i).cast<double>().transpose();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  diag = (hi - lo).norm();
  std::size_t large = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!sel[i]) continue;
    Eigen::Matrix3d R;
    Eigen::Vector3d a;
    axes(g, i, o.k, R, a);
    if (a.maxCoeff() > o.max_extent * diag) sel[i] = 0, ++large;
  }
  if (st) {
    st->gaussians = static_cast<std::size_t>(n);
    st->below_opacity = below;
    st->too_large = large;
    st->selected = static_cast<std::size_t>(std::count(sel.begin(), sel.end(), 1));
  }
  return sel;
}

}  // namespace

SplatProxy splat_proxy(const Gaussians& g, const SplatProxyOptions& o) {
  if (!(o.offset >= 0) || !(o.min_component_fraction >= 0 && o.min_component_fraction < 1))
    throw InvalidInput("splat_proxy: offset must be >= 0 and min_component_fraction in [0, 1)");
  SplatProxy result;
  SplatProxyStats* st = &result.stats;
  double diag = 0;
  const std::vector<char> sel = selection(g, o, st, diag);
  std::vector<Ellipsoid> el;
  Eigen::Vector3d clo = Eigen::Vector3d::Constant(INFINITY), chi = -clo;
  for (Eigen::Index i = 0; i < g.size(); ++i)
    if (sel[i]) {
      const Eigen::Vector3d p = g.means.row(i).cast<double>().transpose();
      clo = clo.cwiseMin(p);
      chi = chi.cwiseMax(p);
    }
  if (!(chi.array() >= clo.array()).all()) throw InvalidInput("splat_proxy: no Gaussian reaches the opacity threshold");
  const double side = std::max((chi - clo).maxCoeff(), 1e-9);
  const double step = side / o.resolution;
  const double rball = std::sqrt(3.0) * step * 1.01;
  const double eps = o.offset * diag;
  Eigen::Vector3d lo = clo, hi = chi;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    if (!sel[i]) continue;
    Eigen::Matrix3d R;
    Eigen::Vector3d a;
    axes(g, i, o.k, R, a);
    a = a.cwiseMax(step);  // resolvable by the grid (and conservative)
    Ellipsoid e;
    e.mu = g.means.row(i).cast<double>().transpose();
    e.A = a.cwiseInverse().asDiagonal() * R.transpose();
    // Half extent of the ellipsoid along axis j: ‖row j of R·diag(a)‖.
    e.box = (R * a.asDiagonal()).rowwise().norm().cwiseMax(rball);
    e.half = e.box.array() + eps;
    lo = lo.cwiseMin(e.mu - e.half);
    hi = hi.cwiseMax(e.mu + e.half);
    el.push_back(e);
  }
  lo.array() -= 3 * step;
  hi.array() += 3 * step;
  // Bins of 4 grid steps holding the Gaussians whose box overlaps them.
  const double bin = 4 * step;
  Eigen::Vector3i nb;
  for (int j = 0; j < 3; ++j) nb(j) = std::max(1, static_cast<int>(std::ceil((hi(j) - lo(j)) / bin)));
  const double cells = static_cast<double>(nb.x()) * nb.y() * nb.z();
  if (cells > 5e7) throw InvalidInput("splat_proxy: grid too large (lower the resolution)");
  auto bin_of = [&](double x, int j) { return std::clamp(static_cast<int>((x - lo(j)) / bin), 0, nb(j) - 1); };
  std::vector<std::uint32_t> count(static_cast<std::size_t>(cells) + 1, 0);
  auto for_bins = [&](const Ellipsoid& e, auto&& fn) {
    const Eigen::Vector3d a = e.mu - e.half, b = e.mu + e.half;
    for (int z = bin_of(a.z(), 2); z <= bin_of(b.z(), 2); ++z)
      for (int y = bin_of(a.y(), 1); y <= bin_of(b.y(), 1); ++y)
        for (int x = bin_of(a.x(), 0); x <= bin_of(b.x(), 0); ++x) fn((static_cast<std::size_t>(z) * nb.y() + y) * nb.x() + x);
  };
  double entries = 0;
  for (const Ellipsoid& e : el) for_bins(e, [&](std::size_t c) { ++count[c + 1]; entries += 1; });
  if (entries > 4e8) throw InvalidInput("splat_proxy: Gaussians too large for the grid (lower max_extent)");
  for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];
  std::vector<std::uint32_t> items(count.back()), fill(count.begin(), count.end() - 1);
  for (std::uint32_t i = 0; i < el.size(); ++i) for_bins(el[i], [&](std::size_t c) { items[fill[c]++] = i; });

  const double far = 2 * step;  // beyond every ellipsoid + ε of the bin
  auto union_field = [&](const Eigen::Vector3d& p) {
    const std::size_t c = (static_cast<std::size_t>(bin_of(p.z(), 2)) * nb.y() + bin_of(p.y(), 1)) * nb.x() + bin_of(p.x(), 0);
    double best = far + eps;
    for (std::uint32_t k = count[c]; k < count[c + 1]; ++k) {
      const Ellipsoid& e = el[items[k]];
      const Eigen::Vector3d d = p - e.mu;
      best = std::min(best, d.norm() - rball);
      // Outside its box a Gaussian is at least the box distance away; this caps the first-order
      // estimate below, which can underestimate far from thin ellipsoids.
      const double box_dist = (d.cwiseAbs() - e.box).cwiseMax(0.0).norm();
      if (box_dist >= best) continue;
      const Eigen::Vector3d u = e.A * d;
      const double m = u.norm();
      if (m > 0) {
        // First-order distance to the unit level of m = ‖A d‖: (m − 1) / ‖∇m‖, ∇m = Aᵀu / m.
        const double gnorm = (e.A.transpose() * u).norm() / m;
        best = std::min(best, std::max((m - 1) / gnorm, box_dist));
      } else {
        best = std::min(best, -1.0 / e.A.norm());
      }
    }
    return best;
  };
  auto field = [&](const Eigen::Vector3d& p) { return union_field(p) - eps; };
  const Mesh level = mesh_implicit(field, lo, hi, step);
  std::size_t nested = 0;
  const Mesh outer = outermost_components(level, &nested);
  // Count the selected centres per component (the component of the closest surface point).
  int ncomp = 0;
  const std::vector<int> comp = face_components(outer, ncomp);
  std::vector<std::size_t> members(ncomp, 0);
  std::vector<int> owner(el.size(), -1);
  {
    const MeshIndex index(outer);
    tbb::parallel_for(std::size_t(0), el.size(), [&](std::size_t i) { owner[i] = comp[index.closest_point(el[i].mu).face]; });
  }
  for (int c : owner) ++members[c];
  std::vector<char> keep(ncomp, 1);
  std::size_t small = 0, dropped = 0;
  for (int c = 0; c < ncomp; ++c)
    if (static_cast<double>(members[c]) < o.min_component_fraction * static_cast<double>(el.size())) {
      keep[c] = 0;
      ++small;
      dropped += members[c];
    }
  result.surface = keep_faces(outer, [&](Eigen::Index f) { return keep[comp[f]] != 0; });
  result.centres.resize(static_cast<Eigen::Index>(el.size() - dropped), 3);
  Eigen::Index r = 0;
  for (std::size_t i = 0; i < el.size(); ++i)
    if (keep[owner[i]]) result.centres.row(r++) = el[i].mu.transpose();
  if (o.core) result.core = mesh_implicit(union_field, lo, hi, step);
  st->step = step;
  st->offset = eps;
  const Eigen::Vector3d ext = hi - lo;
  st->grid_points = static_cast<std::size_t>((ext.x() / step + 1) * (ext.y() / step + 1) * (ext.z() / step + 1));
  st->components_nested = nested;
  st->components_small = small;
  st->components_kept = static_cast<std::size_t>(ncomp) - small;
  st->centres_dropped = dropped;
  return result;
}

}  // namespace sd
