#include <sd/core/cage/proxy.h>
#include <sd/core/error.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/spatial.h>
#include <sd/splat/splat_proxy.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <tuple>
#include <unordered_map>
#include <vector>

namespace sd {

namespace {

constexpr int kMaxCoarsen = 8;

struct Ellipsoid {
  Eigen::Vector3d mu;
  Eigen::Matrix3d A;    ///< maps x − μ to the unit-sphere frame: diag(1/a) Rᵀ
  Eigen::Vector3d box;  ///< axis-aligned half extent of the ellipsoid and the centre ball
};

// Rotation and kσ semi-axes of Gaussian i in double.
void axes(const Gaussians& g, Eigen::Index i, double k, Eigen::Matrix3d& R, Eigen::Vector3d& a) {
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  R = q.toRotationMatrix();
  for (int j = 0; j < 3; ++j) a(j) = k * std::exp(static_cast<double>(g.log_scales(i, j)));
}

// Opacity-weighted quantiles q and 1 − q of values (pairs value, weight; sorted here once) —
// robust against a few far centres.
std::pair<double, double> weighted_quantiles(std::vector<std::pair<double, double>>& vw, double q) {
  std::sort(vw.begin(), vw.end());
  double total = 0;
  for (const auto& [v, w] : vw) total += w;
  auto at = [&](double fraction) {
    double acc = 0;
    for (const auto& [v, w] : vw) {
      acc += w;
      if (acc >= fraction * total) return v;
    }
    return vw.back().first;
  };
  return {at(q), at(1 - q)};
}

// Which Gaussians make the proxy: opacity threshold, then (against robust bounds of what is left)
// too-large, fringe and sparse ones are left out. `diag` receives the robust diagonal.
std::vector<char> selection(const Gaussians& g, const SplatProxyOptions& o, SplatProxyStats* st, double& diag) {
  if (!(o.k > 0) || !(o.resolution >= 8) || !(o.max_extent > 0))
    throw InvalidInput("splat_proxy: k, resolution (>= 8) and max_extent must be positive");
  if (!(o.robust_fraction >= 0 && o.robust_fraction < 0.5) || !(o.fringe_size >= 0) || !(o.fringe_opacity >= 0) ||
      !(o.min_density >= 0))
    throw InvalidInput(
        "splat_proxy: robust_fraction must be in [0, 0.5), fringe_size, fringe_opacity and min_density >= 0");
  const Eigen::Index n = g.size();
  std::vector<char> sel(n, 0);
  std::vector<double> opacity(n), extent(n);
  std::size_t below = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    opacity[i] = sigmoid(g.opacity_logits(i));
    extent[i] = o.k * std::exp(static_cast<double>(g.log_scales.row(i).maxCoeff()));
    if (opacity[i] < o.min_opacity) {
      ++below;
      continue;
    }
    sel[i] = 1;
  }
  // Robust bounds: per axis, the opacity-weighted quantiles robust_fraction and 1 − robust_fraction
  // of the selected centres (a handful of far floaters does not stretch them).
  Eigen::Vector3d lo, hi;
  {
    std::vector<std::pair<double, double>> vw;
    for (int axis = 0; axis < 3; ++axis) {
      vw.clear();
      for (Eigen::Index i = 0; i < n; ++i)
        if (sel[i]) vw.emplace_back(g.means(i, axis), opacity[i]);
      if (vw.empty()) throw InvalidInput("splat_proxy: no Gaussian reaches the opacity threshold");
      std::tie(lo(axis), hi(axis)) = weighted_quantiles(vw, o.robust_fraction);
    }
  }
  diag = std::max((hi - lo).norm(), 1e-9);
  // Too large (background, sky) and fringe: much larger than the scene's typical Gaussian and
  // faint — the soft haze a capture leaves around its borders, not what a user sees as content.
  std::vector<double> ext;
  for (Eigen::Index i = 0; i < n; ++i)
    if (sel[i]) ext.push_back(extent[i]);
  std::nth_element(ext.begin(), ext.begin() + static_cast<std::ptrdiff_t>(ext.size() / 2), ext.end());
  const double median_extent = ext[ext.size() / 2];
  std::size_t large = 0, fringe = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!sel[i]) continue;
    if (extent[i] > o.max_extent * diag) {
      sel[i] = 0, ++large;
    } else if (o.fringe_size > 0 && extent[i] > o.fringe_size * median_extent && opacity[i] < o.fringe_opacity) {
      sel[i] = 0, ++fringe;
    }
  }
  // Sparse: the opacity mass of the centres in a Gaussian's neighbourhood (the 3×3×3 cells of a
  // grid of cell size diag / 32 around it) below min_density × the median over the Gaussians —
  // floaters in empty space.
  std::size_t sparse = 0;
  if (o.min_density > 0) {
    const double cell = diag / 32;
    auto key = [&](long x, long y, long z) {
      return (static_cast<std::uint64_t>(x & 0x1FFFFF) << 42) | (static_cast<std::uint64_t>(y & 0x1FFFFF) << 21) |
             static_cast<std::uint64_t>(z & 0x1FFFFF);
    };
    auto cell_of = [&](Eigen::Index i, long c[3]) {
      for (int k = 0; k < 3; ++k) c[k] = static_cast<long>(std::floor((g.means(i, k) - lo(k)) / cell));
    };
    std::unordered_map<std::uint64_t, double> mass;
    for (Eigen::Index i = 0; i < n; ++i)
      if (sel[i]) {
        long c[3];
        cell_of(i, c);
        mass[key(c[0], c[1], c[2])] += opacity[i];
      }
    std::vector<double> around(n, 0);
    std::vector<double> all;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!sel[i]) continue;
      long c[3];
      cell_of(i, c);
      double m = 0;
      for (long dz = -1; dz <= 1; ++dz)
        for (long dy = -1; dy <= 1; ++dy)
          for (long dx = -1; dx <= 1; ++dx) {
            const auto it = mass.find(key(c[0] + dx, c[1] + dy, c[2] + dz));
            if (it != mass.end()) m += it->second;
          }
      around[i] = m;
      all.push_back(m);
    }
    if (!all.empty()) {
      std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2), all.end());
      const double threshold = o.min_density * all[all.size() / 2];
      for (Eigen::Index i = 0; i < n; ++i)
        if (sel[i] && around[i] < threshold) sel[i] = 0, ++sparse;
    }
  }
  if (st) {
    st->gaussians = static_cast<std::size_t>(n);
    st->below_opacity = below;
    st->too_large = large;
    st->fringe = fringe;
    st->sparse = sparse;
    st->selected = static_cast<std::size_t>(std::count(sel.begin(), sel.end(), 1));
    st->robust_lo = lo;
    st->robust_hi = hi;
  }
  return sel;
}

}  // namespace

long auto_splat_budget(int vertices) { return std::max<long>(15000, 40L * std::max(1, vertices)); }

SplatProxy splat_proxy(const Gaussians& g, const SplatProxyOptions& o) {
  if (!(o.offset >= 0) || !(o.min_component_fraction >= 0 && o.min_component_fraction < 1) || o.coarsen < 0 ||
      o.coarsen > kMaxCoarsen)
    throw InvalidInput("splat_proxy: offset must be >= 0, min_component_fraction in [0, 1) and coarsen in [0, 8]");
  // The factors the surface may be meshed at: a fixed one, or 1 up to the largest.
  const long budget = o.coarsen == 0 ? std::max(0L, o.max_vertices) : 0;
  const int most = o.coarsen > 0 ? o.coarsen : budget > 0 ? kMaxCoarsen : 1;
  SplatProxy result;
  SplatProxyStats* st = &result.stats;
  double diag = 0;
  const std::vector<char> sel = selection(g, o, st, diag);
  std::vector<Ellipsoid> el;
  std::vector<Eigen::Index> source;  // the Gaussian of each ellipsoid
  Eigen::Vector3d clo = Eigen::Vector3d::Constant(INFINITY), chi = -clo;
  for (Eigen::Index i = 0; i < g.size(); ++i)
    if (sel[i]) {
      const Eigen::Vector3d p = g.means.row(i).cast<double>().transpose();
      clo = clo.cwiseMin(p);
      chi = chi.cwiseMax(p);
    }
  if (!(chi.array() >= clo.array()).all())
    throw InvalidInput("splat_proxy: no Gaussian left after the size, fringe and density filters");
  // The grid step from the robust box (the scene's content), the grid itself over every selected
  // ellipsoid.
  const double side = std::max((st->robust_hi - st->robust_lo).cwiseMin(chi - clo).maxCoeff(), 1e-9);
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
    source.push_back(i);
  }
  const double closing = std::max(0.0, o.closing) * diag;
  // Room for the mesher: 3 steps (a coarsened grid reaches one coarse step beyond, coarsen_grid).
  lo.array() -= 3 * step + closing;
  hi.array() += 3 * step + closing;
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
  if (work > 2e10)
    throw InvalidInput("splat_proxy: Gaussians too large for the grid (lower max_extent or the resolution)");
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
  std::vector<double> ungrown;
  if (closing > 0) {
    // The closing changes values outside the grown set only; the core needs the union's own.
    if (o.core) ungrown = grid.values;
    st->closing_points = close_grid(grid, eps, closing);
  }
  st->closing = closing;
  // The surface: on the fine grid at ε, or on a coarsened one. The coarse field is nowhere above
  // the fine one (coarsen_grid), nor above the union's own (before the closing), so any level
  // above both meshers' snaps (0.05 of each step) keeps the fine union strictly inside. A coarse
  // window's minimum lies about one coarse step (along the axes; up to √3 of it diagonally) closer
  // than the point itself: the level is lowered by that to stay about ε out, but no lower.
  // With a budget, each factor's vertex count is counted first and only the chosen one meshed.
  int factor = o.coarsen > 0 ? o.coarsen : 1;
  double surface_level = eps;
  Mesh level;
  bool merged = false;  // grid.values lowered to min(closed, ungrown): once a factor > 1 is tried
  for (;;) {
    GridSamples coarse;
    if (factor == 1) {
      surface_level = eps;
    } else {
      // The closed values are not needed again (factors only grow; the core takes `ungrown`).
      if (!merged && !ungrown.empty())
        for (std::size_t i = 0; i < grid.values.size(); ++i) grid.values[i] = std::min(grid.values[i], ungrown[i]);
      merged = true;
      coarse = coarsen_grid(grid, factor);
      surface_level = std::max(eps - coarse.step, 0.1 * (step + coarse.step));
    }
    const GridSamples& at = factor == 1 ? grid : coarse;
    if (budget <= 0 || factor >= most || count_grid_vertices(at, surface_level) <= static_cast<std::size_t>(budget)) {
      level = mesh_grid(at, surface_level);
      break;
    }
    ++factor;  // each coarser grid costs a fraction of the last
  }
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
    tbb::parallel_for(std::size_t(0), el.size(),
                      [&](std::size_t i) { owner[i] = comp[index.closest_point(el[i].mu).face]; });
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
  // Every Gaussian not among the centres: filtered out, or in a dropped component.
  {
    std::vector<char> in(static_cast<std::size_t>(g.size()), 0);
    for (std::size_t i = 0; i < el.size(); ++i)
      if (keep[owner[i]]) in[static_cast<std::size_t>(source[i])] = 1;
    for (Eigen::Index i = 0; i < g.size(); ++i)
      if (!in[static_cast<std::size_t>(i)]) result.left_out.push_back(i);
  }
  if (o.core) {
    if (!ungrown.empty()) grid.values = std::move(ungrown);
    result.core = mesh_grid(grid, 0);
  }
  st->step = step;
  st->offset = eps;
  st->coarsen = factor;
  st->surface_level = surface_level;
  st->vertex_budget = budget;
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
