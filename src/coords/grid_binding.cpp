#include <fcntl.h>
#include <sd/core/checksum.h>
#include <sd/core/coords/grid_binding.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/memory.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <fstream>
#include <tuple>
#include <unordered_map>

#include "grid_kernel.h"

namespace sd {
namespace {

using Key = std::int64_t;
constexpr int kOffset = 1 << 20;
Key key(int i, int j, int k) {
  return (static_cast<Key>(i + kOffset) << 42) | (static_cast<Key>(j + kOffset) << 21) | static_cast<Key>(k + kOffset);
}

// The quasi-interpolation prefilter along one axis: (−d_{i−1} + 8 d_i − d_{i+1}) / 6.
constexpr double kFilter[3] = {-1.0 / 6, 8.0 / 6, -1.0 / 6};

// A probe edit: the cage's vertices twisted about axis `a` of its box through the box's centre,
// by an angle growing linearly from −30° to 30° along that axis.
Eigen::MatrixX3d twisted(const Eigen::MatrixX3d& V, int a) {
  const Eigen::Vector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff(), c = 0.5 * (lo + hi);
  const double half = std::max(0.5 * (hi(a) - lo(a)), 1e-300);
  Eigen::MatrixX3d out = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::Vector3d p = V.row(i).transpose() - c;
    const double angle = M_PI / 6 * std::clamp(p(a) / half, -1.0, 1.0);
    out.row(i) = (Eigen::AngleAxisd(angle, Eigen::Vector3d::Unit(a)) * p + c).transpose();
  }
  return out;
}

}  // namespace

void cubic_bspline_weights(double t, double w[4], double dw[4]) {
  const double s = 1 - t, t2 = t * t, t3 = t2 * t;
  w[0] = s * s * s / 6, w[1] = (3 * t3 - 6 * t2 + 4) / 6, w[2] = (-3 * t3 + 3 * t2 + 3 * t + 1) / 6, w[3] = t3 / 6;
  dw[0] = -s * s / 2, dw[1] = (9 * t2 - 12 * t) / 6, dw[2] = (-9 * t2 + 6 * t + 3) / 6, dw[3] = t2 / 2;
}

GridBinding GridBinding::bind(const Eigen::MatrixX3d& cage_vertices, std::size_t basis,
                              const Eigen::Ref<const Eigen::MatrixX3d>& points, const Values& values,
                              const Exact& exact,
                              const std::function<Eigen::MatrixX3d(const Eigen::MatrixX3d& moved)>& probe_basis,
                              const GridBindingOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.cells < 1 || o.cells > 4096) throw InvalidInput("grid binding: cells must lie in [1, 4096]");
  if (!(o.position_tolerance > 0) || !(o.jacobian_tolerance > 0))
    throw InvalidInput("grid binding: the tolerances must be positive");
  GridBinding b;
  b.basis_ = static_cast<Eigen::Index>(basis);
  const Eigen::Index n = points.rows();
  b.slot_.assign(static_cast<std::size_t>(n), -1);
  const Eigen::Vector3d cage_lo = cage_vertices.colwise().minCoeff(), cage_hi = cage_vertices.colwise().maxCoeff();
  const double diag = (cage_hi - cage_lo).norm();
  if (n == 0) {
    b.exact_ = exact(points);
    return b;
  }
  const Eigen::Vector3d lo = points.colwise().minCoeff().transpose(), hi = points.colwise().maxCoeff().transpose();
  const double extent = std::max((hi - lo).maxCoeff(), 1e-12 * std::max(diag, 1.0));
  b.lo_ = lo;
  b.h_ = extent / o.cells;
  const double h = b.h_;

  // The points' cells, and the value nodes: each cell's 6³ support (−2 … +3 about its corner).
  std::unordered_map<Key, std::int32_t> cell_id, node_id;
  std::vector<std::array<int, 3>> cells, nodes;
  std::vector<std::int32_t> point_cell(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    std::array<int, 3> c{};
    for (int a = 0; a < 3; ++a)
      c[a] = std::clamp(static_cast<int>(std::floor((points(i, a) - lo(a)) / h)), 0,
                        std::max(0, static_cast<int>(std::ceil((hi(a) - lo(a)) / h)) - 1));
    auto [it, fresh] = cell_id.try_emplace(key(c[0], c[1], c[2]), static_cast<std::int32_t>(cells.size()));
    if (fresh) cells.push_back(c);
    point_cell[static_cast<std::size_t>(i)] = it->second;
  }
  for (const auto& c : cells)
    for (int a = -2; a <= 3; ++a)
      for (int q = -2; q <= 3; ++q)
        for (int r = -2; r <= 3; ++r)
          if (node_id.try_emplace(key(c[0] + a, c[1] + q, c[2] + r), static_cast<std::int32_t>(nodes.size())).second)
            nodes.push_back({c[0] + a, c[1] + q, c[2] + r});
  // A grid with more nodes than half the points costs more than binding the points themselves (a
  // small scene: bulba's 12k Gaussians at 256 cells took 13 s and 1.45 GiB on the grid, 0.17 s and
  // 0.05 GiB exactly): then every point is bound exactly.
  if (static_cast<double>(nodes.size()) > o.max_node_share * static_cast<double>(n)) {
    b.slot_.clear();
    if (static_cast<double>(n) * static_cast<double>(CageBinding::bytes_per_point(basis)) >
        static_cast<double>(o.exact_memory_limit)) {
      b.stats_.declined = true;
      b.stats_.cells = cells.size();
      b.stats_.cell_size = h;
      b.stats_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return b;
    }
    for (Eigen::Index i = 0; i < n; ++i) b.slot_.push_back(-1 - static_cast<std::int32_t>(i));
    b.exact_ = exact(points);
    b.stats_.cells = cells.size();
    b.stats_.points_exact = static_cast<std::size_t>(n);
    b.stats_.cell_size = h;
    b.stats_.bytes = b.exact_.bytes() + b.slot_.size() * 4;
    b.stats_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return b;
  }
  auto node_at = [&](int i, int j, int k) { return node_id.at(key(i, j, k)); };
  auto position = [&](const std::array<int, 3>& q, double shift) {
    return Eigen::Vector3d(lo(0) + (q[0] + shift) * h, lo(1) + (q[1] + shift) * h, lo(2) + (q[2] + shift) * h);
  };

  // The nodes' exact coordinates (values only) and inside flags, stored basis-major (column j of
  // every node contiguous: a drag reads the moved vertices' columns only), written a block of
  // nodes at a time.
  const std::size_t node_count = nodes.size();
  b.nodes_ = node_count;
  b.values_.allocate(node_count * basis);
  std::vector<char> node_inside(node_count);
  constexpr std::size_t kNodeBlock = 64;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, node_count, kNodeBlock),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::vector<double> w(basis * r.size());
                      for (std::size_t q = r.begin(); q != r.end(); ++q)
                        node_inside[q] = values(position(nodes[q], 0), w.data() + (q - r.begin()) * basis) > 0.75;
                      for (std::size_t j = 0; j < basis; ++j)
                        for (std::size_t q = r.begin(); q != r.end(); ++q)
                          b.values_.data()[j * node_count + q] = static_cast<float>(w[(q - r.begin()) * basis + j]);
                    });

  // Candidates: cells whose 6³ support nodes all lie inside the cage (the coordinates are smooth
  // there; across the cage they are only continuous, and Green's are not continued outside at
  // all); their centres bound exactly. (Measured: accepting cells whose corners alone are inside,
  // with the centre's estimate deciding, let Jacobians 3× (MVC) to 20× (Green) the tolerance
  // through near the cage. Probing 8 more points per cell rejected a third of the cells the centre
  // accepts without moving positions closer to exact.)
  std::vector<std::int32_t> candidates;
  for (std::size_t c = 0; c < cells.size(); ++c) {
    bool inside = true;
    for (int a = -2; a <= 3 && inside; ++a)
      for (int q = -2; q <= 3 && inside; ++q)
        for (int r = -2; r <= 3 && inside; ++r)
          inside = node_inside[static_cast<std::size_t>(node_at(cells[c][0] + a, cells[c][1] + q, cells[c][2] + r))];
    if (inside) candidates.push_back(static_cast<std::int32_t>(c));
  }
  constexpr int kProbes = 1;
  const double probe_at[kProbes][3] = {{0.5, 0.5, 0.5}};
  Eigen::MatrixX3d centres(static_cast<Eigen::Index>(kProbes * candidates.size()), 3);
  for (std::size_t k = 0; k < candidates.size(); ++k)
    for (int e = 0; e < kProbes; ++e) {
      const auto& c = cells[static_cast<std::size_t>(candidates[k])];
      centres.row(static_cast<Eigen::Index>(kProbes * k + static_cast<std::size_t>(e))) =
          Eigen::Vector3d(lo(0) + (c[0] + probe_at[e][0]) * h, lo(1) + (c[1] + probe_at[e][1]) * h,
                          lo(2) + (c[2] + probe_at[e][2]) * h);
    }
  const CageBinding at_centres = exact(centres);

  // Coefficient nodes (the spline's 4³ about each candidate) and their 27 prefilter taps.
  std::unordered_map<Key, std::int32_t> coef_id;
  b.cell_coef_.resize(64 * candidates.size());
  b.cell_at_.resize(candidates.size());
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const auto& c = cells[static_cast<std::size_t>(candidates[k])];
    b.cell_at_[k] = c;
    for (int a = 0; a < 4; ++a)
      for (int q = 0; q < 4; ++q)
        for (int r = 0; r < 4; ++r) {
          const int i = c[0] - 1 + a, j = c[1] - 1 + q, l = c[2] - 1 + r;
          auto [it, fresh] = coef_id.try_emplace(key(i, j, l), static_cast<std::int32_t>(b.coef_taps_.size() / 27));
          if (fresh)
            for (int p = -1; p <= 1; ++p)
              for (int s = -1; s <= 1; ++s)
                for (int t = -1; t <= 1; ++t) b.coef_taps_.push_back(node_at(i + p, j + s, l + t));
          b.cell_coef_[64 * k + static_cast<std::size_t>((a * 4 + q) * 4 + r)] = it->second;
        }
  }

  if (!b.build_rows()) throw Error("GridBinding::bind: inconsistent coefficient rows");
  // The probe twists at every candidate's centre: interpolated against exact.
  std::vector<char> accepted(candidates.size(), 1);
  for (std::size_t k = 0; k < candidates.size(); ++k)
    for (int e = 0; e < kProbes; ++e)
      accepted[k] = accepted[k] &&
                    at_centres.inside(static_cast<Eigen::Index>(kProbes * k + static_cast<std::size_t>(e))) >= 0.75f;
  std::vector<double> pos_err(candidates.size(), 0), jac_err(candidates.size(), 0);
  Prepared probe;
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::MatrixX3d moved = twisted(cage_vertices, axis);
    const Eigen::MatrixX3d delta = probe_basis ? probe_basis(moved) : Eigen::MatrixX3d(moved - cage_vertices);
    b.prepare_into(probe, delta);
    const Prepared& p = probe;
    tbb::parallel_for(std::size_t(0), candidates.size(), [&](std::size_t k) {
      for (int e = 0; e < kProbes; ++e) {
        const Eigen::Index row = static_cast<Eigen::Index>(kProbes * k + static_cast<std::size_t>(e));
        const Eigen::Vector3d x = centres.row(row).transpose();
        Eigen::Vector3d d, ex;
        Eigen::Matrix3d J, Jex;
        b.interpolate(p.packed.data(), static_cast<std::int32_t>(k), x, d, &J);
        J += Eigen::Matrix3d::Identity();
        at_centres.map(row, x, delta, ex, &Jex);
        pos_err[k] = std::max(pos_err[k], (x + d - ex).norm() / diag);
        jac_err[k] = std::max(jac_err[k], (J - Jex).norm() / Jex.norm());
      }
    });
  }
  // Interpolated cells: the accepted candidates, renumbered (their tables compacted).
  std::vector<std::int32_t> cell_slot(cells.size(), -1);
  std::size_t kept = 0;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    if (!accepted[k] || pos_err[k] > o.position_tolerance || jac_err[k] > o.jacobian_tolerance) continue;
    std::copy_n(b.cell_coef_.begin() + static_cast<std::ptrdiff_t>(64 * k), 64,
                b.cell_coef_.begin() + static_cast<std::ptrdiff_t>(64 * kept));
    b.cell_at_[kept] = b.cell_at_[k];
    cell_slot[static_cast<std::size_t>(candidates[k])] = static_cast<std::int32_t>(kept);
    b.stats_.max_position_error = std::max(b.stats_.max_position_error, pos_err[k]);
    b.stats_.max_jacobian_error = std::max(b.stats_.max_jacobian_error, jac_err[k]);
    ++kept;
  }
  b.cell_coef_.resize(64 * kept);
  b.cell_at_.resize(kept);
  if (!b.build_rows()) throw Error("GridBinding::bind: inconsistent coefficient rows");

  // The points: interpolated in kept cells, else bound exactly.
  std::vector<Eigen::Index> exact_points;
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::int32_t s = cell_slot[static_cast<std::size_t>(point_cell[static_cast<std::size_t>(i)])];
    if (s >= 0) {
      b.slot_[static_cast<std::size_t>(i)] = s;
    } else {
      b.slot_[static_cast<std::size_t>(i)] = -1 - static_cast<std::int32_t>(exact_points.size());
      exact_points.push_back(i);
    }
  }
  Eigen::MatrixX3d ex(static_cast<Eigen::Index>(exact_points.size()), 3);
  for (std::size_t k = 0; k < exact_points.size(); ++k)
    ex.row(static_cast<Eigen::Index>(k)) = points.row(exact_points[k]);
  b.exact_ = exact(ex);

  GridBindingStats& st = b.stats_;
  st.nodes = nodes.size();
  st.coefficients = b.coef_taps_.size() / 27;
  st.cells = cells.size();
  st.cells_interpolated = kept;
  st.points_exact = exact_points.size();
  st.points_interpolated = static_cast<std::size_t>(n) - exact_points.size();
  st.cell_size = h;
  st.bytes = b.values_.size() * sizeof(float) + b.coef_taps_.size() * 4 + b.cell_coef_.size() * 4 + b.slot_.size() * 4 +
             b.row_at_.size() * 4 + b.run_coef_.size() * 4 + b.exact_.bytes();
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return b;
}

namespace {
// The interpolation kernel of the widest instruction set this CPU has.
detail::GridKernel pick_grid_kernel() {
#if defined(__clang__) && __clang_major__ < 16
  // Clang before 16 knows no micro-architecture levels here: their features one by one.
  const bool v3 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
                  __builtin_cpu_supports("bmi2");
  const bool v4 = v3 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                  __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
                  __builtin_cpu_supports("avx512vl");
#else
  const bool v3 = __builtin_cpu_supports("x86-64-v3"), v4 = __builtin_cpu_supports("x86-64-v4");
#endif
  return v4 ? detail::grid_points_avx512 : v3 ? detail::grid_points_avx2 : detail::grid_points_sse2;
}
detail::GridKernel grid_kernel() {
  static const detail::GridKernel kernel = pick_grid_kernel();
  return kernel;
}
}  // namespace

void GridBinding::map_batch(const Prepared& p, const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* x,
                            Eigen::Vector3d* out, Eigen::Matrix3d* J) const {
  detail::GridPoints batch;
  batch.h = h_;
  batch.coefficients = p.packed.data();
  std::size_t point_of[detail::kGridBatch];
  auto flush = [&] {
    grid_kernel()(batch);
    for (int l = 0; l < batch.n; ++l) {
      const std::size_t k = point_of[l];
      out[k] = x[k] + Eigen::Vector3d(batch.d[l][0], batch.d[l][1], batch.d[l][2]);
      for (int e = 0; e < 3; ++e)
        for (int a = 0; a < 3; ++a) J[k](e, a) = batch.J[l][3 * e + a] + (e == a ? 1.0 : 0.0);
    }
    batch.n = 0;
  };
  for (std::size_t k = 0; k < n; ++k) {
    const std::int32_t s = slot_[static_cast<std::size_t>(idx[k])];
    if (s < 0) {
      exact_point(p, -1 - s, x[k], out[k], &J[k]);
      continue;
    }
    batch.rows[batch.n] = row_at_.data() + 16 * static_cast<std::size_t>(s);
    cell_position(s, x[k], batch.t[batch.n]);
    point_of[batch.n++] = k;
    if (batch.n == detail::kGridBatch) flush();
  }
  if (batch.n) flush();
}

void GridBinding::exact_point(const Prepared& p, Eigen::Index e, const Eigen::Vector3d& x, Eigen::Vector3d& out,
                              Eigen::Matrix3d* J) const {
  // What CageBinding::map gives (the same sums, kept per target in p.exact).
  const double* v = p.exact.data() + 12 * static_cast<std::size_t>(e);
  out = x + Eigen::Vector3d(v[0], v[1], v[2]);
  if (J) *J << 1 + v[3], v[4], v[5], v[6], 1 + v[7], v[8], v[9], v[10], 1 + v[11];
}

void GridBinding::prefetch(const Prepared& p, Eigen::Index first, std::size_t count) const {
  const std::size_t end = std::min(slot_.size(), static_cast<std::size_t>(first) + count);
  for (std::size_t i = static_cast<std::size_t>(first); i < end; ++i)
    if (const std::int32_t s = slot_[i]; s >= 0) {  // the cell's row offsets (64 bytes, perhaps over two lines)
      const std::int32_t* rows = row_at_.data() + 16 * static_cast<std::size_t>(s);
      __builtin_prefetch(rows, 0, 2);
      __builtin_prefetch(rows + 15, 0, 2);
    }
}

float GridBinding::inside(Eigen::Index i) const {
  const std::int32_t s = slot_[static_cast<std::size_t>(i)];
  return s >= 0 ? 1.0f : exact_.inside(-1 - s);
}

namespace {
// d[3q + k] += Σ_{j in rows} column_j[q] · delta(j, k), over blocks of nodes in parallel.
void accumulate(const float* values, std::size_t nodes, const std::vector<Eigen::Index>& rows,
                const Eigen::MatrixX3d& delta, std::vector<double>& d) {
  constexpr std::size_t kBlock = 2048;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nodes, kBlock), [&](const tbb::blocked_range<std::size_t>& r) {
    const std::size_t first = r.begin(), count = r.size();
    std::vector<double> acc(3 * count, 0.0);
    double* __restrict a0 = acc.data();
    double* __restrict a1 = a0 + count;
    double* __restrict a2 = a1 + count;
    for (const Eigen::Index j : rows) {
      const double dx = delta(j, 0), dy = delta(j, 1), dz = delta(j, 2);
      const float* __restrict col = values + static_cast<std::size_t>(j) * nodes + first;
      for (std::size_t q = 0; q < count; ++q) {
        const double v = col[q];
        a0[q] += v * dx, a1[q] += v * dy, a2[q] += v * dz;
      }
    }
    for (std::size_t q = 0; q < count; ++q) {
      double* out = d.data() + 3 * (first + q);
      out[0] += a0[q], out[1] += a1[q], out[2] += a2[q];
    }
  });
}
}  // namespace

void GridBinding::add_exact(Prepared& p, const std::vector<Eigen::Index>& rows, const Eigen::MatrixX3d& delta) const {
  // CageBinding::map's sums over `rows`, added to each exactly bound point's (a drag: the rows
  // that changed, by their change).
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, exact_.points(), 64),
                    [&](const tbb::blocked_range<Eigen::Index>& r) {
                      for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
                        double* e = p.exact.data() + 12 * static_cast<std::size_t>(i);
                        for (const Eigen::Index t : rows)
                          exact_.add_term(i, t, delta(t, 0), delta(t, 1), delta(t, 2), e);
                      }
                    });
}

void GridBinding::prefilter(Prepared& p) const {
  // The spline's coefficients: the separable prefilter of the node displacements.
  const std::size_t ncoef = coef_taps_.size() / 27;
  p.coef.resize(3 * ncoef);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ncoef, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      double s[3] = {0, 0, 0};
      const std::int32_t* tap = coef_taps_.data() + 27 * c;
      for (int a = 0; a < 3; ++a)
        for (int q = 0; q < 3; ++q)
          for (int t = 0; t < 3; ++t, ++tap) {
            const double w = kFilter[a] * kFilter[q] * kFilter[t];
            const double* dn = p.d.data() + 3 * static_cast<std::size_t>(*tap);
            for (int k = 0; k < 3; ++k) s[k] += w * dn[k];
          }
      for (int k = 0; k < 3; ++k) p.coef[3 * c + static_cast<std::size_t>(k)] = s[k];
    }
  });
}

GridBinding::Prepared GridBinding::prepare(const Eigen::MatrixX3d& delta) const {
  Prepared p;
  prepare_into(p, delta);
  return p;
}

void GridBinding::prepare_into(Prepared& p, const Eigen::MatrixX3d& delta) const {
  if (delta.rows() != basis_) throw InvalidInput("grid binding: the displacement has the wrong basis size");
  p.delta = delta;
  // Node displacements d_n = Σ_j c_j(n) Δ_j over the rows that move anything (into p's buffers
  // when they have the size: first touches of fresh pages cost more than the sums here).
  p.d.resize(3 * nodes_);
  std::fill(p.d.begin(), p.d.end(), 0.0);
  std::vector<Eigen::Index> rows;
  for (Eigen::Index j = 0; j < basis_; ++j)
    if (!delta.row(j).isZero(0)) rows.push_back(j);
  accumulate(values_.data(), nodes_, rows, delta, p.d);
  prefilter(p);
  pack(p);
  p.exact.resize(12 * static_cast<std::size_t>(exact_.points()));
  std::fill(p.exact.begin(), p.exact.end(), 0.0);
  add_exact(p, rows, delta);
  p.incremental = false;
}

std::size_t GridBinding::update(Prepared& p, const Eigen::MatrixX3d& delta) const {
  if (delta.rows() != basis_ || p.delta.rows() != basis_ || p.d.size() != 3 * nodes_)
    throw InvalidInput("grid binding: the displacement has the wrong basis size");
  std::vector<Eigen::Index> rows;
  for (Eigen::Index j = 0; j < basis_; ++j)
    if (delta.row(j) != p.delta.row(j)) rows.push_back(j);
  p.incremental = true;
  if (rows.empty()) return 0;
  if (2 * rows.size() > static_cast<std::size_t>(basis_)) {  // most rows moved: the full sum costs no more
    prepare_into(p, delta);
    return rows.size();
  }
  Eigen::MatrixX3d change = Eigen::MatrixX3d::Zero(basis_, 3);
  for (const Eigen::Index j : rows) change.row(j) = delta.row(j) - p.delta.row(j);
  accumulate(values_.data(), nodes_, rows, change, p.d);
  add_exact(p, rows, change);
  for (const Eigen::Index j : rows) p.delta.row(j) = delta.row(j);
  prefilter(p);
  pack(p);
  return rows.size();
}

bool GridBinding::build_rows() {
  // A cell's coefficients as 16 rows (z, y) of 4 nodes along x, each row a run of 4 in one array:
  // the rows of the grid's lines (y, z) that some cell reads, merged where they overlap, so every
  // coefficient is stored once (neighbouring cells share 3 of 4 nodes per axis) and the cells' 4³
  // blocks, 64 times the coefficients, are never written out. (Cell k reads nodes x − 1 … x + 2.)
  struct Row {
    std::int64_t z, y, x;
    std::uint32_t ref;  // 16 k + 4 r + q: cell k, row (z offset r, y offset q)
  };
  const std::size_t cells = cell_at_.size();
  if (cells > UINT32_MAX / 16) return false;  // (Row::ref)
  std::vector<Row> rows(16 * cells);
  for (std::size_t k = 0; k < cells; ++k)
    for (int r = 0; r < 4; ++r)
      for (int q = 0; q < 4; ++q)
        rows[16 * k + static_cast<std::size_t>(4 * r + q)] = {
            std::int64_t(cell_at_[k][2]) - 1 + r, std::int64_t(cell_at_[k][1]) - 1 + q,
            std::int64_t(cell_at_[k][0]) - 1, static_cast<std::uint32_t>(16 * k + 4 * r + q)};
  std::sort(rows.begin(), rows.end(),
            [](const Row& a, const Row& b) { return std::tie(a.z, a.y, a.x) < std::tie(b.z, b.y, b.x); });
  row_at_.assign(16 * cells, 0);
  run_coef_.clear();
  std::int64_t run_z = 0, run_y = 0, run_x = 0, run_end = 0;
  std::size_t run_slot = 0;
  bool open = false;
  for (const Row& w : rows) {
    if (!open || w.z != run_z || w.y != run_y || w.x > run_end + 1) {
      run_z = w.z, run_y = w.y, run_x = w.x, run_end = w.x - 1, run_slot = run_coef_.size(), open = true;
    }
    for (; run_end < w.x + 3; ++run_end) run_coef_.push_back(-1);
    const std::size_t slot = run_slot + static_cast<std::size_t>(w.x - run_x);
    if (4 * (slot + 4) > static_cast<std::size_t>(INT32_MAX)) return false;
    row_at_[w.ref] = static_cast<std::int32_t>(4 * slot);
    const std::size_t k = w.ref / 16, r = (w.ref / 4) % 4, q = w.ref % 4;
    for (std::size_t a = 0; a < 4; ++a) {
      const std::int32_t c = cell_coef_[64 * k + (a * 4 + q) * 4 + r];
      std::int32_t& at = run_coef_[slot + a];
      if (at >= 0 && at != c) return false;  // two cells disagree on a node (a corrupt file)
      at = c;
    }
  }
  return true;
}

void GridBinding::pack(Prepared& p) const {
  // The coefficients in their rows' order, 4 floats each (3 components and a zero), so the kernel
  // reads a row (4 nodes along x) as 16 contiguous floats. Float: the coefficients' rounding moves
  // a point by 6e-8 of its displacement.
  const std::size_t slots = run_coef_.size();
  p.packed.resize(4 * slots);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, slots, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const double* c = p.coef.data() + 3 * static_cast<std::size_t>(run_coef_[k]);
      float* o = p.packed.data() + 4 * k;
      o[0] = static_cast<float>(c[0]), o[1] = static_cast<float>(c[1]), o[2] = static_cast<float>(c[2]), o[3] = 0;
    }
  });
}

void GridBinding::cell_position(std::int32_t cell, const Eigen::Vector3d& x, float t[3]) const {
  const auto& c = cell_at_[static_cast<std::size_t>(cell)];
  const double inv_h = 1 / h_;
  for (int a = 0; a < 3; ++a) t[a] = static_cast<float>(std::clamp((x(a) - lo_(a)) * inv_h - c[a], 0.0, 1.0));
}

void GridBinding::interpolate(const float* packed, std::int32_t cell, const Eigen::Vector3d& x, Eigen::Vector3d& d,
                              Eigen::Matrix3d* J) const {
  // The kernel for one point (map_batch's arithmetic: the same bits).
  detail::GridPoints one;
  one.n = 1;
  one.h = h_;
  one.coefficients = packed;
  one.rows[0] = row_at_.data() + 16 * static_cast<std::size_t>(cell);
  cell_position(cell, x, one.t[0]);
  grid_kernel()(one);
  d = Eigen::Vector3d(one.d[0][0], one.d[0][1], one.d[0][2]);
  if (J)
    for (int e = 0; e < 3; ++e)
      for (int a = 0; a < 3; ++a) (*J)(e, a) = one.J[0][3 * e + a];
}

void GridBinding::map(const Prepared& p, Eigen::Index i, const Eigen::Vector3d& x, Eigen::Vector3d& out,
                      Eigen::Matrix3d* J) const {
  const std::int32_t s = slot_[static_cast<std::size_t>(i)];
  if (s < 0) {
    exact_point(p, -1 - s, x, out, J);
    return;
  }
  Eigen::Vector3d d;
  interpolate(p.packed.data(), s, x, d, J);
  out = x + d;
  if (J) *J += Eigen::Matrix3d::Identity();
}

}  // namespace sd

// ---- The grid binding cache file ----------------------------------------------------------------
//
// A header (below, ending in its own CRC-32), the binding's arrays one after another (node values,
// prefilter taps, cells' coefficient nodes, cells' grid positions, per-point slots, the exact
// points' records), then a CRC-32 per 4 MiB block of each array and "CRC1" (the exact binding's
// cache, binding.cpp, checks its blocks the same way). Read whole, each array straight into its
// place: every count is checked against the file size before anything is allocated, every
// checksum and every index before the binding is used.
namespace sd {
namespace {
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
constexpr bool kGridCompareCrcs = false;  // fuzzing: mutations must reach the checks behind the checksums
#else
constexpr bool kGridCompareCrcs = true;
#endif
constexpr char kGridMagic[8] = {'S', 'D', 'G', 'R', 'I', 'D', 'B', '\0'};
constexpr char kGridTrailer[4] = {'C', 'R', 'C', '1'};
constexpr std::uint32_t kGridEndian = 0x01020304u;
constexpr std::uint64_t kGridBlock = 4u << 20;
struct GridHeader {
  char magic[8];
  std::uint32_t version, endian;
  std::uint64_t n, basis, points_fp, cage_fp;  // the BindingKey
  std::uint64_t cells_option;                  // GridBindingOptions
  double position_tolerance, jacobian_tolerance, max_node_share;
  std::uint64_t nodes, coefficients, kept, exact;  // array sizes
  std::uint64_t cells_seen;                        // stats: the points' cells
  double lo[3], h;
  double max_position_error, max_jacobian_error;
  std::uint64_t reserved[2];
  std::uint32_t pad, crc;  // the CRC-32 of every byte before it
};
static_assert(sizeof(GridHeader) == 192);

// The arrays' byte sizes in file order, from a header (each bounded, so the sum cannot overflow).
std::array<std::uint64_t, 6> section_bytes(const GridHeader& h) {
  return {4 * h.nodes * h.basis,
          4 * 27 * h.coefficients,
          4 * 64 * h.kept,
          4 * 3 * h.kept,
          4 * h.n,
          h.exact * CageBinding::bytes_per_point(h.basis)};
}
std::uint64_t block_count(std::uint64_t bytes) { return (bytes + kGridBlock - 1) / kGridBlock; }
// The CRC-32 of each 4 MiB block of one section, in parallel.
void block_crcs(const void* data, std::uint64_t bytes, std::vector<std::uint32_t>& out) {
  const std::uint64_t blocks = block_count(bytes), first = out.size();
  out.resize(first + blocks);
  const char* p = static_cast<const char*>(data);
  tbb::parallel_for(std::uint64_t(0), blocks, [&](std::uint64_t b) {
    out[first + b] = crc32(p + b * kGridBlock, std::min(kGridBlock, bytes - b * kGridBlock));
  });
}
}  // namespace

void GridBinding::save(const std::filesystem::path& path, const BindingKey& key, const GridBindingOptions& o) const {
  GridHeader h{};
  std::memcpy(h.magic, kGridMagic, 8);
  h.version = kCacheVersion, h.endian = kGridEndian;
  h.n = key.points, h.basis = key.basis, h.points_fp = key.points_fingerprint, h.cage_fp = key.cage_fingerprint;
  if (h.n != static_cast<std::uint64_t>(points()) || h.basis != static_cast<std::uint64_t>(basis_))
    throw Error("GridBinding::save: the key is not this binding's");
  h.cells_option = static_cast<std::uint64_t>(o.cells);
  h.position_tolerance = o.position_tolerance, h.jacobian_tolerance = o.jacobian_tolerance;
  h.max_node_share = o.max_node_share;
  h.nodes = nodes_, h.coefficients = coef_taps_.size() / 27, h.kept = cell_at_.size();
  h.exact = static_cast<std::uint64_t>(exact_.points());
  h.cells_seen = stats_.cells;
  for (int a = 0; a < 3; ++a) h.lo[a] = lo_(a);
  h.h = h_;
  h.max_position_error = stats_.max_position_error, h.max_jacobian_error = stats_.max_jacobian_error;
  const auto sizes = section_bytes(h);
  std::vector<std::int32_t> cells(3 * cell_at_.size());
  for (std::size_t c = 0; c < cell_at_.size(); ++c)
    for (int a = 0; a < 3; ++a) cells[3 * c + static_cast<std::size_t>(a)] = cell_at_[c][static_cast<std::size_t>(a)];
  const void* section[6] = {values_.data(), coef_taps_.data(), cell_coef_.data(),
                            cells.data(),   slot_.data(),      exact_.data_.data()};
  std::vector<std::uint32_t> trailer;
  for (int k = 0; k < 6; ++k) block_crcs(section[k], sizes[static_cast<std::size_t>(k)], trailer);
  h.crc = crc32(&h, offsetof(GridHeader, crc));
  std::uint32_t magic;
  std::memcpy(&magic, kGridTrailer, 4);
  trailer.push_back(magic);
  AtomicFile file(path);
  file.stream().write(reinterpret_cast<const char*>(&h), sizeof h);
  for (int k = 0; k < 6; ++k)
    if (sizes[static_cast<std::size_t>(k)])
      file.stream().write(static_cast<const char*>(section[k]),
                          static_cast<std::streamsize>(sizes[static_cast<std::size_t>(k)]));
  file.stream().write(reinterpret_cast<const char*>(trailer.data()), static_cast<std::streamsize>(4 * trailer.size()));
  file.commit();
}

GridBinding GridBinding::load(const std::filesystem::path& path, const BindingKey& expect,
                              const GridBindingOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string name = path.string();
  const std::uintmax_t size = check_input_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(name + ": cannot open the grid binding cache");
  GridHeader h{};
  in.read(reinterpret_cast<char*>(&h), static_cast<std::streamsize>(std::min<std::uintmax_t>(size, sizeof h)));
  if (!in && !in.eof()) throw IoError(name + ": read failed");
  if (size < 8 || std::memcmp(h.magic, kGridMagic, 8) != 0) {
    const bool exact_cache = size >= 8 && std::memcmp(h.magic, "SDCAGEB", 8) == 0;
    throw InvalidInput(name + (exact_cache ? ": an exact binding's cache, not a grid binding's (use --binding exact, "
                                             "or another cache file)"
                                           : ": not a splatdeform grid binding cache (wrong magic)"));
  }
  if (size < sizeof h) throw InvalidInput(name + ": not a grid binding cache (too short)");
  if (kGridCompareCrcs && h.crc != crc32(&h, offsetof(GridHeader, crc)))
    throw InvalidInput(name + ": corrupt grid binding cache: the header fails its checksum; delete it to rebind");
  if (h.endian != kGridEndian)
    throw InvalidInput(name + ": grid binding cache written on a machine of the other byte order");
  if (h.version != kCacheVersion)
    throw InvalidInput(name + ": grid binding cache version " + std::to_string(h.version) +
                       ", this build reads version " + std::to_string(kCacheVersion) + "; delete it to rebind");
  const bool counts_ok = h.basis >= 4 && h.basis <= (1u << 24) && h.n <= (std::uint64_t(1) << 36) &&
                         h.nodes <= (std::uint64_t(1) << 31) && h.coefficients <= h.nodes &&
                         h.kept <= (std::uint64_t(1) << 31) && h.exact <= h.n &&
                         h.nodes * h.basis <= (std::uint64_t(1) << 40);
  if (!counts_ok) throw InvalidInput(name + ": corrupt grid binding cache header");
  const auto sizes = section_bytes(h);
  std::uint64_t total = 0, blocks = 0;
  for (const std::uint64_t s : sizes) total += s, blocks += block_count(s);
  const std::uint64_t expect_size = sizeof h + total + 4 * (blocks + 1);
  if (size != expect_size)
    throw InvalidInput(name + ": grid binding cache is " + std::to_string(size) + " bytes, its header says " +
                       std::to_string(expect_size) + " (truncated or corrupt)");
  in.clear();
  in.seekg(static_cast<std::streamoff>(sizeof h + total));
  std::vector<std::uint32_t> trailer(blocks + 1);
  if (!in.read(reinterpret_cast<char*>(trailer.data()), static_cast<std::streamsize>(4 * trailer.size())))
    throw IoError(name + ": read failed");
  if (std::memcmp(&trailer.back(), kGridTrailer, 4) != 0)
    throw InvalidInput(name + ": corrupt grid binding cache (no checksum trailer)");
  if ((expect.points && expect.points != h.n) ||
      (expect.points_fingerprint && expect.points_fingerprint != h.points_fp))
    throw InvalidInput(name + ": grid binding cache was made for other points (" + std::to_string(h.n) +
                       " of them, or other positions); delete it or choose another cache file");
  if ((expect.basis && expect.basis != h.basis) || (expect.cage_fingerprint && expect.cage_fingerprint != h.cage_fp))
    throw InvalidInput(name +
                       ": grid binding cache was made for another rest cage (or other coordinates); delete it "
                       "or choose another cache file");
  if (h.cells_option != static_cast<std::uint64_t>(o.cells) || h.position_tolerance != o.position_tolerance ||
      h.jacobian_tolerance != o.jacobian_tolerance || h.max_node_share != o.max_node_share)
    throw InvalidInput(name + ": grid binding cache was made with other grid options (" +
                       std::to_string(h.cells_option) + " cells, tolerance " + std::to_string(h.position_tolerance) +
                       "," + std::to_string(h.jacobian_tolerance) + "); delete it or choose another cache file");
  check_memory(static_cast<double>(total), name + ": the grid binding");
  GridBinding b;
  b.basis_ = static_cast<Eigen::Index>(h.basis);
  b.nodes_ = h.nodes;
  b.lo_ = Eigen::Vector3d(h.lo[0], h.lo[1], h.lo[2]);
  b.h_ = h.h;
  if (!b.lo_.allFinite() || !(h.h > 0) || !std::isfinite(h.h))
    throw InvalidInput(name + ": corrupt grid binding cache (its grid's origin or cell size)");
  std::vector<std::int32_t> cells;
  b.coef_taps_.resize(sizes[1] / 4);
  b.cell_coef_.resize(sizes[2] / 4);
  cells.resize(sizes[3] / 4);
  b.slot_.resize(sizes[4] / 4);
  b.exact_.n_ = static_cast<Eigen::Index>(h.exact);
  b.exact_.nv_ = static_cast<Eigen::Index>(h.basis);
  // The two large arrays (node values, exact records) mapped from the page cache where the system
  // allows (no zeroing, no copy: the first touch of fresh pages was most of a read), else read.
  std::uint64_t offset[6];
  offset[0] = sizeof h;
  for (int k = 1; k < 6; ++k) offset[k] = offset[k - 1] + sizes[static_cast<std::size_t>(k - 1)];
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  const bool mapped_values = fd >= 0 && b.values_.map(fd, offset[0], sizes[0] / 4);
  const bool mapped_exact = fd >= 0 && b.exact_.data_.map(fd, offset[5], sizes[5] / 4);
  if (fd >= 0) ::close(fd);
  if (!mapped_values) b.values_.allocate(sizes[0] / 4);
  if (!mapped_exact) b.exact_.data_.allocate(sizes[5] / 4);
  void* section[6] = {b.values_.data(), b.coef_taps_.data(), b.cell_coef_.data(),
                      cells.data(),     b.slot_.data(),      b.exact_.data_.data()};
  const bool mapped[6] = {mapped_values, false, false, false, false, mapped_exact};
  std::vector<std::uint32_t> crcs;
  for (int k = 0; k < 6; ++k) {
    const std::uint64_t bytes = sizes[static_cast<std::size_t>(k)];
    if (bytes && !mapped[k]) {
      in.seekg(static_cast<std::streamoff>(offset[k]));
      if (!in.read(static_cast<char*>(section[k]), static_cast<std::streamsize>(bytes)))
        throw IoError(name + ": read failed");
    }
    if (kGridCompareCrcs) block_crcs(section[k], bytes, crcs);
  }
  if (kGridCompareCrcs)
    for (std::uint64_t k = 0; k < blocks; ++k)
      if (crcs[k] != trailer[k])
        throw InvalidInput(name + ": corrupt grid binding cache: block " + std::to_string(k) + " of " +
                           std::to_string(blocks) + " fails its checksum; delete it to rebind");
  b.cell_at_.resize(h.kept);
  for (std::size_t c = 0; c < h.kept; ++c) b.cell_at_[c] = {cells[3 * c], cells[3 * c + 1], cells[3 * c + 2]};
  // Every index in range (a file that passed its checksums may still come from a fuzzer).
  auto bad = [&](const char* what) { throw InvalidInput(name + ": corrupt grid binding cache (" + what + ")"); };
  for (const std::int32_t t : b.coef_taps_)
    if (t < 0 || static_cast<std::uint64_t>(t) >= h.nodes) bad("a prefilter tap out of range");
  for (const std::int32_t c : b.cell_coef_)
    if (c < 0 || static_cast<std::uint64_t>(c) >= h.coefficients) bad("a cell's coefficient out of range");
  std::size_t interpolated = 0;
  for (const std::int32_t s : b.slot_) {
    if (s >= 0 ? static_cast<std::uint64_t>(s) >= h.kept
               : static_cast<std::uint64_t>(-1 - static_cast<std::int64_t>(s)) >= h.exact)
      bad("a point's slot out of range");
    interpolated += s >= 0;
  }
  if (!b.build_rows()) bad("cells whose coefficient rows disagree");
  GridBindingStats& st = b.stats_;
  st.nodes = h.nodes;
  st.coefficients = h.coefficients;
  st.cells = h.cells_seen;
  st.cells_interpolated = h.kept;
  st.points_interpolated = interpolated;
  st.points_exact = h.exact;
  st.cell_size = h.h;
  st.max_position_error = h.max_position_error;
  st.max_jacobian_error = h.max_jacobian_error;
  st.bytes = b.values_.size() * sizeof(float) + b.coef_taps_.size() * 4 + b.cell_coef_.size() * 4 + b.slot_.size() * 4 +
             b.row_at_.size() * 4 + b.run_coef_.size() * 4 + b.exact_.bytes();
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return b;
}

}  // namespace sd
