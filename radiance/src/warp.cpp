#include <sd/core/coords/rotation.h>
#include <sd/core/error.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <mutex>

namespace sd {

namespace {
bool in_box(const NestedCageMap& e, const Eigen::Vector3d& x) {
  return (x.array() >= e.lo().array()).all() && (x.array() <= e.hi().array()).all();
}
}  // namespace

void WarpStats::add(const WarpStats& o) {
  pulled += o.pulled, moved += o.moved, vacated += o.vacated, from_grid += o.from_grid, polished += o.polished;
  solved += o.solved, exact += o.exact, folded += o.folded, iterations += o.iterations,
      non_converged += o.non_converged;
  max_iterations = std::max(max_iterations, o.max_iterations);
  det_min = std::min(det_min, o.det_min), det_max = std::max(det_max, o.det_max);
}

FieldWarp::FieldWarp(std::vector<NestedCageMap> edits)
    : edits_(std::move(edits)), stats_([n = edits_.size()] { return std::vector<WarpStats>(n); }) {}

WarpStats FieldWarp::stats(std::size_t k) const {
  WarpStats sum;
  for (const std::vector<WarpStats>& local : stats_) sum.add(local[k]);
  return sum;
}

void FieldWarp::use_grid(const InverseGridOptions& options, const NerfModel* model, const OccupancyGrid* occupancy) {
  grids_.clear();
  for (std::size_t k = 0; k < edits_.size(); ++k) {
    InverseGridOptions o = options;
    if (model && occupancy && k + 1 == edits_.size()) {
      const int r = occupancy->resolution();
      Eigen::Vector3d blo, ext;
      model->unit_frame(blo, ext);
      o.needed = [occupancy, r, blo, ext](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
        int c0[3], c1[3];
        for (int a = 0; a < 3; ++a) {
          c0[a] = static_cast<int>(std::floor((lo(a) - blo(a)) / ext(a) * r)),
          c1[a] = static_cast<int>(std::floor((hi(a) - blo(a)) / ext(a) * r));
          if (c1[a] < 0 || c0[a] >= r) return false;  // outside the field's box: no samples
          c0[a] = std::max(c0[a], 0), c1[a] = std::min(c1[a], r - 1);
        }
        for (int k3 = c0[2]; k3 <= c1[2]; ++k3)
          for (int j = c0[1]; j <= c1[1]; ++j)
            for (int i = c0[0]; i <= c1[0]; ++i)
              if (occupancy->occupied_cell(i, j, k3)) return true;
        return false;
      };
    }
    grids_.emplace_back(edits_[k], o);
  }
}

FieldWarp::Pulled FieldWarp::pull(const Eigen::Vector3d& y) const {
  Pulled p;
  p.x = y;
  std::vector<WarpStats>& local = stats_.local();
  for (std::size_t k = edits_.size(); k-- > 0;) {  // the last edit is undone first
    const NestedCageMap& e = edits_[k];
    if (!in_box(e, p.x)) continue;
    WarpStats& st = local[k];
    ++st.pulled;
    if (!grids_.empty()) {
      const NestedInverseGrid::Lookup l = grids_[k].lookup(p.x);
      if (l.answer != NestedInverseGrid::Answer::Exact) {
        ++st.from_grid;
        if (l.answer == NestedInverseGrid::Answer::Polished) ++st.polished;
        if (l.answer == NestedInverseGrid::Answer::Solved) ++st.solved;
        if (l.answer == NestedInverseGrid::Answer::Vacated) {
          p.empty = p.moved = true;
          ++st.vacated, ++st.moved;
          return p;
        }
        if (l.answer == NestedInverseGrid::Answer::Unmoved) continue;
        if (l.x != p.x || l.Rt != Eigen::Matrix3d::Identity()) p.moved = true, ++st.moved;
        if (l.Rt != Eigen::Matrix3d::Identity()) p.Rt = l.Rt * p.Rt;
        p.x = l.x;
        continue;
      }
    }
    ++st.exact;
    const NestedCageMap::Inverse g = e.inverse(p.x);
    st.iterations += static_cast<std::uint64_t>(g.iterations);
    st.max_iterations = std::max(st.max_iterations, static_cast<std::uint64_t>(g.iterations));
    if (!g.converged) ++st.non_converged;
    if (g.vacated) {
      p.empty = p.moved = true;
      ++st.vacated, ++st.moved;
      return p;
    }
    if (g.region == NestedCageMap::Region::Outside) continue;
    const Eigen::Matrix3d& J = g.J;  // f's Jacobian at g.x, from Newton
    if (g.x != p.x || J != Eigen::Matrix3d::Identity()) {
      p.moved = true, ++st.moved;
      if (g.converged) {  // (where Newton stalled, J is the stall point's: not f's there)
        const double det = J.determinant();
        st.det_min = std::min(st.det_min, det), st.det_max = std::max(st.det_max, det);
        if (!(det > 0)) ++st.folded;
      }
    }
    if (J != Eigen::Matrix3d::Identity()) p.Rt = polar_rotation(J).transpose() * p.Rt;  // (I stays I, to the bit)
    p.x = g.x;
  }
  return p;
}

Eigen::Vector3d FieldWarp::push(const Eigen::Vector3d& x) const {
  Eigen::Vector3d y = x;
  for (const NestedCageMap& e : edits_) y = e.forward(y);
  return y;
}

Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> occupied_points(const NerfModel& m) {
  const std::array<float, 3> lo = m.box_lo(), hi = m.box_hi();
  std::vector<Eigen::RowVector3f> pts;
  const OccupancyGrid& g = m.occupancy();
  const int r = g.resolution();
  Eigen::Vector3d flo, fext;
  m.unit_frame(flo, fext);
  const int first = m.outer() ? r / 4 : 0, last = m.outer() ? r - r / 4 : r;  // the scene box's cells
  for (int k = first; k < last; ++k)
    for (int j = first; j < last; ++j)
      for (int i = first; i < last; ++i)
        if (g.occupied_cell(i, j, k)) {
          const Eigen::Vector3d c = flo + (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(fext) / r;
          pts.push_back(c.cast<float>().transpose());
        }
  if (pts.empty())
    for (int k = 0; k < 8; ++k) {
      Eigen::RowVector3f p;
      for (int a = 0; a < 3; ++a)
        p(a) = (k >> a) & 1 ? hi[static_cast<std::size_t>(a)] : lo[static_cast<std::size_t>(a)];
      pts.push_back(p);
    }
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> out(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t n = 0; n < pts.size(); ++n) out.row(static_cast<Eigen::Index>(n)) = pts[n];
  return out;
}

Gaussians occupied_gaussians(const NerfModel& m) {
  const auto centres = occupied_points(m);
  Gaussians g;
  const bool any = m.occupancy().occupied_fraction() > 0;
  g.resize(any ? centres.rows() : 0, 0);
  if (!any) return g;
  Eigen::Vector3d flo, fext;
  m.unit_frame(flo, fext);
  const Eigen::Vector3f half = (0.5 * fext / m.occupancy().resolution()).cast<float>();
  for (Eigen::Index i = 0; i < centres.rows(); ++i) {
    g.means.row(i) = centres.row(i);
    g.rotations.row(i) << 1, 0, 0, 0;
    for (int a = 0; a < 3; ++a) g.log_scales(i, a) = std::log(half(a));
    g.opacity_logits(i) = 4;
  }
  return g;
}

Gaussians density_gaussians(const NerfModel& m, int sub, int threads) {
  if (sub < 1 || sub > 16)
    throw InvalidInput("density Gaussians: subdivisions " + std::to_string(sub) + " not in 1..16");
  const OccupancyGrid& grid = m.occupancy();
  const int r = grid.resolution();
  const int first = m.outer() ? r / 4 : 0, last = m.outer() ? r - r / 4 : r;  // the scene box's cells
  std::vector<float> u;                                                       // unit-cube sample points
  for (int k = first; k < last; ++k)
    for (int j = first; j < last; ++j)
      for (int i = first; i < last; ++i) {
        if (!grid.occupied_cell(i, j, k)) continue;
        for (int c = 0; c < sub; ++c)
          for (int b = 0; b < sub; ++b)
            for (int a = 0; a < sub; ++a) {
              u.push_back((i + (a + 0.5f) / sub) / r);
              u.push_back((j + (b + 0.5f) / sub) / r);
              u.push_back((k + (c + 0.5f) / sub) / r);
            }
      }
  const std::size_t n = u.size() / 3;
  std::vector<float> sigma(n);
  if (n) m.field().density(u.data(), n, sigma.data(), threads);
  Eigen::Vector3d flo, fext;
  m.unit_frame(flo, fext);
  const double h = 1.0 / (double(r) * sub);  // sub-cell, unit cube
  const double s = 0.6;                      // standard deviation in sub-cells
  const double spread = 1.0 / (2 * M_PI * s * s);
  std::vector<std::size_t> keep;
  std::vector<float> alpha;
  for (std::size_t p = 0; p < n; ++p) {
    const double a = std::min(0.99, 1 - std::exp(-double(sigma[p]) * h * m.density_scale() * spread));
    if (a >= 1.0 / 255) keep.push_back(p), alpha.push_back(static_cast<float>(a));
  }
  Gaussians g;
  g.resize(static_cast<Eigen::Index>(keep.size()), 0);
  for (std::size_t q = 0; q < keep.size(); ++q) {
    const Eigen::Index i = static_cast<Eigen::Index>(q);
    const float* x = &u[3 * keep[q]];
    for (int a = 0; a < 3; ++a) {
      g.means(i, a) = static_cast<float>(flo(a) + x[a] * fext(a));
      g.log_scales(i, a) = static_cast<float>(std::log(s * h * fext(a)));
    }
    g.rotations.row(i) << 1, 0, 0, 0;
    g.opacity_logits(i) = std::log(alpha[q] / (1 - alpha[q]));
    g.sh.row(i).setConstant(0.5f);
  }
  return g;
}

OccupancyGrid edited_occupancy(const NerfModel& m, const FieldWarp& warp, std::size_t* left_box) {
  const OccupancyGrid& g = m.occupancy();
  const int r = g.resolution();
  // Cells map to world linearly over the scene box (unit_frame); with an outer region, edits must
  // stay inside the box, where that holds.
  Eigen::Vector3d blo, ext;
  m.unit_frame(blo, ext);
  if (m.outer()) {
    Eigen::Vector3d box_lo, box_hi;
    for (int a = 0; a < 3; ++a)
      box_lo(a) = m.box_lo()[static_cast<std::size_t>(a)], box_hi(a) = m.box_hi()[static_cast<std::size_t>(a)];
    for (const NestedCageMap& e : warp.edits())
      if ((e.lo().array() < box_lo.array()).any() || (e.hi().array() > box_hi.array()).any())
        throw InvalidInput(e.options().name +
                           ".outer: the outer cage reaches beyond the field's scene box; a field with an outer region "
                           "(scene contraction) is edited inside its box only");
  }
  auto cell_lo = [&](int i, int j, int k) {
    return Eigen::Vector3d(blo + Eigen::Vector3d(i, j, k).cwiseProduct(ext) / r);
  };
  auto reached = [&](int i, int j, int k) {  // the cell overlaps some edit's outer box
    const Eigen::Vector3d a = cell_lo(i, j, k), b = cell_lo(i + 1, j + 1, k + 1);
    for (const NestedCageMap& e : warp.edits())
      if ((a.array() <= e.hi().array()).all() && (b.array() >= e.lo().array()).all()) return true;
    return false;
  };
  auto index = [&](int i, int j, int k) { return (static_cast<std::size_t>(k) * r + j) * r + i; };
  std::vector<std::uint8_t> bits = g.bits();
  std::vector<std::size_t> pushed;  // occupied canonical cells within reach
  for (int k = 0; k < r; ++k)
    for (int j = 0; j < r; ++j)
      for (int i = 0; i < r; ++i)
        if (reached(i, j, k)) {
          if (g.occupied_cell(i, j, k)) pushed.push_back(index(i, j, k));
          bits[index(i, j, k)] = 0;  // occupied again only by what lands there
        }
  std::mutex lock;
  std::atomic<std::size_t> outside{0};
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, pushed.size(), 16), [&](const tbb::blocked_range<std::size_t>& range) {
        std::vector<std::size_t> hit;
        for (std::size_t c = range.begin(); c != range.end(); ++c) {
          const int i = static_cast<int>(pushed[c] % r), j = static_cast<int>(pushed[c] / r % r),
                    k = static_cast<int>(pushed[c] / (std::size_t(r) * r));
          // 3³ points inside the cell (none on its faces: an identity edit lands each in its own cell).
          bool left = false;
          for (int a = 0; a < 27; ++a) {
            const Eigen::Vector3d f((a % 3 + 0.5) / 3, (a / 3 % 3 + 0.5) / 3, (a / 9 + 0.5) / 3);
            const Eigen::Vector3d x = blo + (Eigen::Vector3d(i, j, k) + f).cwiseProduct(ext) / r;
            const Eigen::Vector3d u = (warp.push(x) - blo).cwiseQuotient(ext) * r;
            const int ci = std::clamp(static_cast<int>(std::floor(u(0))), 0, r - 1),
                      cj = std::clamp(static_cast<int>(std::floor(u(1))), 0, r - 1),
                      ck = std::clamp(static_cast<int>(std::floor(u(2))), 0, r - 1);
            const double in_lo = m.outer() ? 0.25 * r : 0, in_hi = m.outer() ? 0.75 * r : r;  // the scene box's cells
            if ((u.array() >= in_lo).all() && (u.array() < in_hi).all())
              hit.push_back(index(ci, cj, ck));
            else
              left = true;
          }
          if (left) ++outside;
        }
        const std::lock_guard<std::mutex> guard(lock);
        for (std::size_t h : hit) bits[h] = 1;
      });
  if (left_box) *left_box = outside;
  OccupancyGrid out(g.options());
  out.set_state(g.values(), std::move(bits));
  return out;
}

}  // namespace sd
