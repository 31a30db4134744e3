#include <sd/core/cage/proxy.h>
#include <sd/core/error.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/spatial.h>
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
    lo = lo.cwiseMin(e.mu - e.box - Eigen::Vector3d::Constant(eps));
    hi = hi.cwiseMax(e.mu + e.box + Eigen::Vector3d::Constant(eps));
    el.push_back(e);
  }
  lo.array() -= 3 * step;
  hi.array() += 3 * step;
  // Scatter: every Gaussian writes its distance estimate into the grid points of its window (its
  // box grown by ε and two steps: beyond that the value only needs to be "far"). Each z-slice is
  // owned by one task, so the minimum needs no atomics.
  const double far = 2 * step + eps;
  GridSamples grid = empty_grid(lo, hi, step, far);
  const double reach = eps + 2 * step;
  std::vector<std::vector<std::uint32_t>> slices(static_cast<std::size_t>(grid.nz));
  double work = 0;
  auto range = [&](double c, double h, int axis, long n, long& i0, long& i1) {
    i0 = std::max(0L, static_cast<long>(std::floor((c - h - lo(axis)) / step)));
    i1 = std::min(n - 1, static_cast<long>(std::ceil((c + h - lo(axis)) / step)));
  };
  for (std::uint32_t g = 0; g < el.size(); ++g) {
    const Ellipsoid& e = el[g];
    long x0, x1, y0, y1, z0, z1;
    range(e.mu.x(), e.box.x() + reach, 0, grid.nx, x0, x1);
    range(e.mu.y(), e.box.y() + reach, 1, grid.ny, y0, y1);
    range(e.mu.z(), e.box.z() + reach, 2, grid.nz, z0, z1);
    work += static_cast<double>(x1 - x0 + 1) * static_cast<double>(y1 - y0 + 1) * static_cast<double>(z1 - z0 + 1);
    for (long z = z0; z <= z1; ++z) slices[static_cast<std::size_t>(z)].push_back(g);
  }
  if (work > 2e10) throw InvalidInput("splat_proxy: Gaussians too large for the grid (lower max_extent or the resolution)");
  tbb::parallel_for(0L, grid.nz, [&](long z) {
    for (std::uint32_t g : slices[static_cast<std::size_t>(z)]) {
      const Ellipsoid& e = el[g];
      long x0, x1, y0, y1;
      range(e.mu.x(), e.box.x() + reach, 0, grid.nx, x0, x1);
      range(e.mu.y(), e.box.y() + reach, 1, grid.ny, y0, y1);
      for (long y = y0; y <= y1; ++y)
        for (long x = x0; x <= x1; ++x) {
          double& best = grid.values[grid.index(x, y, z)];
          const Eigen::Vector3d d = grid.position(x, y, z) - e.mu;
          // Outside its box a Gaussian is at least the box distance away; this also caps the
          // first-order estimate below, which can underestimate far from thin ellipsoids.
          const double box_dist = (d.cwiseAbs() - e.box).cwiseMax(0.0).norm();
          if (box_dist >= best) continue;
          double v = d.norm() - rball;
          const Eigen::Vector3d u = e.A * d;
          const double m = u.norm();
          if (m > 0) {
            // First-order distance to the unit level of m = ‖A d‖: (m − 1) / ‖∇m‖, ∇m = Aᵀu / m.
            // Outside the ellipsoid it is floored by the box distance; inside it stays negative
            // (a floor of 0 there would put the interior on the level set of the ungrown union,
            // which the mesher snaps outside, and would make later Gaussians skip the point).
            const double gnorm = (e.A.transpose() * u).norm() / m;
            const double est = (m - 1) / gnorm;
            v = std::min(v, m >= 1 ? std::max(est, box_dist) : est);
          } else {
            v = std::min(v, -1.0 / e.A.norm());
          }
          best = std::min(best, v);
        }
    }
  });
  const Mesh level = mesh_grid(grid, eps);
  std::size_t nested = 0;
  const OuterComponents oc = outermost_components(level);
  const Mesh& outer = oc.mesh;
  nested = oc.removed;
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
  if (o.core) result.core = mesh_grid(grid, 0);
  st->step = step;
  st->offset = eps;
  const Eigen::Vector3d ext = hi - lo;
  st->grid_points = static_cast<std::size_t>((ext.x() / step + 1) * (ext.y() / step + 1) * (ext.z() / step + 1));
  st->components_nested = nested;
  st->components_small = small;
  st->components_kept = static_cast<std::size_t>(ncomp) - small;
  st->centres_dropped = dropped;
  st->surface_vertices = static_cast<std::size_t>(result.surface.V.rows());
  st->surface_faces = static_cast<std::size_t>(result.surface.F.rows());
  return result;
}

}  // namespace sd
