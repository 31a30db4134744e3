#include <sd/core/mesh/check.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/winding.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace sd {

double winding_number(const Mesh& m, const Eigen::Vector3d& p) {
  double total = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose() - p;
    const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose() - p;
    const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose() - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2.0 * std::atan2(num, den);  // solid angle of the triangle
  }
  return total / (4.0 * M_PI);
}

namespace {

// The mesh is a closed chain: every directed edge a→b is matched by as many b→a. Then the winding
// number is an integer away from the surface, constant on each connected part of space without it.
bool closed_chain(const Mesh& m) {
  std::unordered_map<std::uint64_t, int> count;
  count.reserve(static_cast<std::size_t>(3 * m.F.rows()));
  auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; };
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::uint32_t>(m.F(f, k)), b = static_cast<std::uint32_t>(m.F(f, (k + 1) % 3));
      if (a == b) continue;
      if (a < b)
        ++count[key(a, b)];
      else
        --count[key(b, a)];
    }
  for (const auto& [edge, c] : count)
    if (c != 0) return false;
  return true;
}

// The per-point sum for the points listed in `which`, in parallel.
void sum_at(const Mesh& m, const Eigen::Ref<const Eigen::MatrixX3d>& points, const std::vector<Eigen::Index>& which,
            Eigen::VectorXd& w) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, which.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t k = r.begin(); k != r.end(); ++k)
                        w(which[k]) = winding_number(m, points.row(which[k]).transpose());
                    });
}

std::vector<Eigen::Index> every(Eigen::Index n) {
  std::vector<Eigen::Index> all(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) all[static_cast<std::size_t>(i)] = i;
  return all;
}
}  // namespace

Eigen::VectorXd winding_numbers(const Mesh& m, const Eigen::Ref<const Eigen::MatrixX3d>& points) {
  const Eigen::Index n = points.rows();
  Eigen::VectorXd w(n);
  // Many points against a closed mesh: one evaluation per grid cell that no face comes near (the
  // value is the same integer for every point in it, so it is rounded), the per-point sum for the
  // points in cells the surface may cross and outside the grid. 10^6 splat centres against a
  // 300-vertex cage cost 600 solid angles each otherwise.
  if (n < 4096 || m.F.rows() < 8 || !closed_chain(m)) {
    sum_at(m, points, every(n), w);
    return w;
  }
  Eigen::Vector3d lo, hi;
  bounding_box(m, lo, hi);  // stray vertices only widen the grid
  const double diag = (hi - lo).norm();
  if (!(diag > 0) || !std::isfinite(diag)) {
    sum_at(m, points, every(n), w);
    return w;
  }
  // Cells of about a quarter of the typical face size, at most 96 along an axis.
  const Eigen::Vector3d ext = (hi - lo).cwiseMax(1e-12 * diag);
  const int res = std::clamp(static_cast<int>(std::ceil(4 * std::sqrt(static_cast<double>(m.F.rows())))), 8, 96);
  const double cell = ext.maxCoeff() / res;
  int nc[3];
  for (int k = 0; k < 3; ++k) nc[k] = std::max(1, static_cast<int>(std::ceil(ext(k) / cell)));
  const std::size_t ncells = static_cast<std::size_t>(nc[0]) * nc[1] * nc[2];
  auto index_of = [&](int x, int y, int z) { return (static_cast<std::size_t>(z) * nc[1] + y) * nc[0] + x; };
  auto centre = [&](int x, int y, int z) {
    return Eigen::Vector3d(lo + cell * Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5));
  };
  // A cell is (maybe) crossed when a face comes within its half-diagonal of its centre, with a
  // margin for rounding: a conservative test, only ever too cautious.
  std::vector<char> crossed(ncells, 0);
  const double reach = 0.5 * std::sqrt(3.0) * cell * (1 + 1e-6) + 1e-9 * diag;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose(), b = m.V.row(m.F(f, 1)).transpose(),
                          c = m.V.row(m.F(f, 2)).transpose();
    const Eigen::Vector3d flo = a.cwiseMin(b).cwiseMin(c), fhi = a.cwiseMax(b).cwiseMax(c);
    int c0[3], c1[3];
    for (int k = 0; k < 3; ++k) {
      c0[k] = std::clamp(static_cast<int>(std::floor((flo(k) - lo(k)) / cell)) - 1, 0, nc[k] - 1);
      c1[k] = std::clamp(static_cast<int>(std::floor((fhi(k) - lo(k)) / cell)) + 1, 0, nc[k] - 1);
    }
    for (int z = c0[2]; z <= c1[2]; ++z)
      for (int y = c0[1]; y <= c1[1]; ++y)
        for (int x = c0[0]; x <= c1[0]; ++x) {
          char& flag = crossed[index_of(x, y, z)];
          if (flag) continue;
          const Eigen::Vector3d q = centre(x, y, z);
          if ((closest_point_on_triangle(q, a, b, c) - q).norm() <= reach) flag = 1;
        }
  }
  // Points in uncrossed cells take their cell's value (one evaluation per cell holding points).
  std::vector<Eigen::Index> exact;
  std::vector<int> cell_of(static_cast<std::size_t>(n), -1);
  std::vector<char> wanted(ncells, 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    int c[3];
    bool in = true;
    for (int k = 0; k < 3 && in; ++k) {
      const double t = std::floor((points(i, k) - lo(k)) / cell);
      in = t >= 0 && t < nc[k];
      c[k] = in ? static_cast<int>(t) : 0;
    }
    const std::size_t ci = in ? index_of(c[0], c[1], c[2]) : 0;
    if (!in || crossed[ci]) {
      exact.push_back(i);  // outside the box (0 up to rounding) or near the surface
      continue;
    }
    cell_of[static_cast<std::size_t>(i)] = static_cast<int>(ci);
    wanted[ci] = 1;
  }
  std::vector<std::size_t> cells;
  for (std::size_t ci = 0; ci < ncells; ++ci)
    if (wanted[ci]) cells.push_back(ci);
  std::vector<double> value(ncells, 0.0);
  tbb::parallel_for(std::size_t{0}, cells.size(), [&](std::size_t k) {
    const std::size_t ci = cells[k];
    const int x = static_cast<int>(ci % static_cast<std::size_t>(nc[0]));
    const int y = static_cast<int>((ci / static_cast<std::size_t>(nc[0])) % static_cast<std::size_t>(nc[1]));
    const int z = static_cast<int>(ci / (static_cast<std::size_t>(nc[0]) * nc[1]));
    value[ci] = std::round(winding_number(m, centre(x, y, z)));
  });
  for (Eigen::Index i = 0; i < n; ++i)
    if (cell_of[static_cast<std::size_t>(i)] >= 0)
      w(i) = value[static_cast<std::size_t>(cell_of[static_cast<std::size_t>(i)])];
  sum_at(m, points, exact, w);
  return w;
}

}  // namespace sd
