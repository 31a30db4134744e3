#include <sd/core/error.h>
#include <sd/core/mesh/implicit.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_map>
#include <vector>

namespace sd {

GridSamples sample_grid(const ScalarField& f, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step) {
  GridSamples g = empty_grid(lo, hi, step, 0.0);
  tbb::parallel_for(0L, g.nz, [&](long k) {
    for (long j = 0; j < g.ny; ++j)
      for (long i = 0; i < g.nx; ++i) g.values[g.index(i, j, k)] = f(g.position(i, j, k));
  });
  return g;
}

GridSamples empty_grid(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step, double fill) {
  if (!(step > 0) || !(hi.array() > lo.array()).all())
    throw InvalidInput("mesh_implicit: empty box or non-positive step");
  const Eigen::Vector3d ext = hi - lo;
  GridSamples g;
  g.lo = lo;
  g.step = step;
  g.nx = static_cast<long>(std::ceil(ext.x() / step)) + 1;
  g.ny = static_cast<long>(std::ceil(ext.y() / step)) + 1;
  g.nz = static_cast<long>(std::ceil(ext.z() / step)) + 1;
  if (static_cast<double>(g.nx) * g.ny * g.nz > 2.0e9) throw InvalidInput("mesh_implicit: grid too large");
  g.values.assign(static_cast<std::size_t>(g.nx * g.ny * g.nz), fill);
  return g;
}

Mesh mesh_implicit(const ScalarField& f, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step) {
  return mesh_grid(sample_grid(f, lo, hi, step));
}

namespace {
// 1D squared distance transform of f (n samples, unit spacing) into d: d(q) = min_p (q − p)² + f(p).
void edt_1d(const double* f, long n, double* d, std::vector<long>& v, std::vector<double>& z) {
  v.resize(static_cast<std::size_t>(n));
  z.resize(static_cast<std::size_t>(n) + 1);
  long k = -1;
  for (long q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    while (k >= 0) {
      const long p = v[k];
      const double s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s <= z[k]) {
        --k;
      } else {
        ++k;
        v[k] = q;
        z[k] = s;
        z[k + 1] = INFINITY;
        break;
      }
    }
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -INFINITY;
      z[1] = INFINITY;
    }
  }
  if (k < 0) {
    for (long q = 0; q < n; ++q) d[q] = INFINITY;
    return;
  }
  long j = 0;
  for (long q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double t = q - v[j];
    d[q] = t * t + f[v[j]];
  }
}
}  // namespace

std::vector<double> distance_transform(const GridSamples& grid, const std::vector<char>& inside) {
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  if (inside.size() != grid.values.size()) throw InvalidInput("distance_transform: one flag per grid point expected");
  std::vector<double> d(inside.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = inside[i] ? 0.0 : INFINITY;
  // Along x, then y, then z (squared distances in grid units), each line independently.
  auto pass = [&](long lines, long n, auto&& at) {
    tbb::parallel_for(0L, lines, [&](long line) {
      std::vector<double> f(static_cast<std::size_t>(n)), out(static_cast<std::size_t>(n));
      std::vector<long> v;
      std::vector<double> z;
      for (long q = 0; q < n; ++q) f[q] = d[at(line, q)];
      edt_1d(f.data(), n, out.data(), v, z);
      for (long q = 0; q < n; ++q) d[at(line, q)] = out[q];
    });
  };
  pass(ny * nz, nx, [&](long line, long q) { return static_cast<std::size_t>(line * nx + q); });
  pass(nx * nz, ny, [&](long line, long q) { return grid.index(line % nx, q, line / nx); });
  pass(nx * ny, nz, [&](long line, long q) { return grid.index(line % nx, line / nx, q); });
  for (double& x : d) x = std::sqrt(x) * grid.step;
  return d;
}

GridSamples coarsen_grid(const GridSamples& fine, int factor) {
  if (factor < 1) throw InvalidInput("coarsen_grid: the factor must be at least 1");
  if (factor == 1) return fine;
  if (fine.values.empty()) throw InvalidInput("coarsen_grid: empty grid");
  const long c = factor;
  // Coarse point I sits at fine index c·(I − 1): one coarse step beyond the fine grid on each side,
  // so that the coarse boundary sees only the fine boundary's values (and no window reaches past
  // the band the fine grid keeps clear). Windows past the fine grid hold its largest value.
  const double outside = *std::max_element(fine.values.begin(), fine.values.end());
  auto coarse_count = [c](long n) { return (n - 1 + c - 1) / c + 3; };
  // One axis at a time: the minimum over ±c fine points around each coarse point (separable: the
  // minimum over the box is the minimum of the per-axis minima).
  GridSamples g = fine;
  for (int axis = 0; axis < 3; ++axis) {
    const long n[3] = {g.nx, g.ny, g.nz};
    long m[3] = {n[0], n[1], n[2]};
    m[axis] = coarse_count(n[axis]);
    std::vector<double> out(static_cast<std::size_t>(m[0] * m[1] * m[2]));
    tbb::parallel_for(0L, m[2], [&](long k) {
      for (long j = 0; j < m[1]; ++j)
        for (long i = 0; i < m[0]; ++i) {
          long at[3] = {i, j, k};
          const long centre = (at[axis] - 1) * c;
          double best = outside;
          for (long q = std::max(0L, centre - c); q <= std::min(n[axis] - 1, centre + c); ++q) {
            at[axis] = q;
            best = std::min(best, g.values[static_cast<std::size_t>((at[2] * n[1] + at[1]) * n[0] + at[0])]);
          }
          out[static_cast<std::size_t>((k * m[1] + j) * m[0] + i)] = best;
        }
    });
    g.nx = m[0], g.ny = m[1], g.nz = m[2];
    g.values = std::move(out);
  }
  g.step = fine.step * static_cast<double>(c);
  g.lo = fine.lo - Eigen::Vector3d::Constant(g.step);
  return g;
}

std::size_t close_grid(GridSamples& grid, double level, double radius) {
  if (!(radius > 0)) return 0;
  std::vector<char> in(grid.values.size());
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = grid.values[i] < level;
  const std::vector<double> out = distance_transform(grid, in);
  // Dilated set D = {distance to the set ≤ r}; the closing keeps the points farther than r from
  // the complement of D.
  std::vector<char> not_d(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) not_d[i] = !(out[i] <= radius);
  const std::vector<double> back = distance_transform(grid, not_d);
  std::size_t added = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    // r − (distance to the complement of D): negative inside the closing, distance-like near it.
    const double c = radius - back[i];
    if (!in[i] && c < 0) ++added;
    grid.values[i] = std::min(grid.values[i], level + c);
  }
  return added;
}

std::size_t count_grid_vertices(const GridSamples& grid, double offset) {
  // The edges of mesh_grid's Kuhn split from a grid point: the three axes, the three face
  // diagonals and the cube diagonal, all toward +x, +y, +z.
  static const int dirs[7][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 0}, {0, 1, 1}, {1, 0, 1}, {1, 1, 1}};
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  return tbb::parallel_reduce(
      tbb::blocked_range<long>(0, nz), std::size_t(0),
      [&](const tbb::blocked_range<long>& r, std::size_t n) {
        for (long k = r.begin(); k < r.end(); ++k)
          for (long j = 0; j < ny; ++j)
            for (long i = 0; i < nx; ++i) {
              const bool in = grid.values[grid.index(i, j, k)] - offset < 0;
              for (const auto& d : dirs) {
                const long a = i + d[0], b = j + d[1], c = k + d[2];
                if (a < nx && b < ny && c < nz && (grid.values[grid.index(a, b, c)] - offset < 0) != in) ++n;
              }
            }
        return n;
      },
      std::plus<>());
}

Mesh mesh_grid(const GridSamples& grid, double offset) {
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const double step = grid.step;
  auto gid = [&](long i, long j, long k) { return (k * ny + j) * nx + i; };
  auto gpos = [&](long i, long j, long k) { return grid.position(i, j, k); };
  std::vector<double> val(grid.values.size());
  const double snap = 0.05 * step;
  tbb::parallel_for(std::size_t(0), val.size(), [&](std::size_t n) {
    // Keep the surface a little away from grid vertices: a crossing right at a grid vertex
    // would put several output vertices (nearly) on top of each other (sliver triangles).
    double v = grid.values[n] - offset;
    if (std::abs(v) < snap) v = v < 0 ? -snap : snap;
    val[n] = v;
  });

  std::vector<Eigen::Vector3d> verts;
  std::vector<Eigen::Vector3i> tris;
  std::unordered_map<std::uint64_t, int> edge_vertex;
  auto edge_point = [&](long a, long b, const Eigen::Vector3d& pa, const Eigen::Vector3d& pb) -> int {
    const long lo_id = std::min(a, b), hi_id = std::max(a, b);
    const std::uint64_t key = static_cast<std::uint64_t>(lo_id) * static_cast<std::uint64_t>(nx * ny * nz) + hi_id;
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double va = val[a], vb = val[b];
    const double t = va / (va - vb);
    verts.push_back(pa + t * (pb - pa));
    const int id = static_cast<int>(verts.size() - 1);
    edge_vertex.emplace(key, id);
    return id;
  };
  // Kuhn split of the unit cube into 6 tetrahedra sharing the diagonal (0,0,0)-(1,1,1).
  static const int corner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0},
                                   {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  static const int tets[6][4] = {{0, 1, 3, 7}, {0, 3, 2, 7}, {0, 2, 6, 7}, {0, 6, 4, 7}, {0, 4, 5, 7}, {0, 5, 1, 7}};
  for (long k = 0; k + 1 < nz; ++k)
    for (long j = 0; j + 1 < ny; ++j)
      for (long i = 0; i + 1 < nx; ++i) {
        long id[8];
        Eigen::Vector3d p[8];
        bool any_in = false, any_out = false;
        for (int c = 0; c < 8; ++c) {
          id[c] = gid(i + corner[c][0], j + corner[c][1], k + corner[c][2]);
          p[c] = gpos(i + corner[c][0], j + corner[c][1], k + corner[c][2]);
          (val[id[c]] < 0 ? any_in : any_out) = true;
        }
        if (!any_in || !any_out) continue;
        for (const auto& t : tets) {
          int in[4], out[4], ni = 0, no = 0;
          for (int c = 0; c < 4; ++c) (val[id[t[c]]] < 0 ? in[ni++] : out[no++]) = t[c];
          if (ni == 0 || no == 0) continue;
          // Orientation is decided on the tetrahedron's grid vertices, never on the interpolated
          // points (which may coincide when the surface passes through a grid vertex).
          if (ni == 1 || no == 1) {
            // One vertex separated from three: one triangle. Its corners lie on the rays from the
            // single vertex s to the other three, so it winds like (o0, o1, o2) seen from s.
            const bool single_in = ni == 1;
            const int s = single_in ? in[0] : out[0];
            const int* o3 = single_in ? out : in;
            const int a = edge_point(id[s], id[o3[0]], p[s], p[o3[0]]);
            int b = edge_point(id[s], id[o3[1]], p[s], p[o3[1]]);
            int c = edge_point(id[s], id[o3[2]], p[s], p[o3[2]]);
            const Eigen::Vector3d n = (p[o3[1]] - p[o3[0]]).cross(p[o3[2]] - p[o3[0]]);
            const bool away_from_s = n.dot(p[o3[0]] - p[s]) > 0;
            // Outward means away from the inside: away from s when s is the inside vertex.
            if (away_from_s != single_in) std::swap(b, c);
            tris.emplace_back(a, b, c);
          } else {
            // Two and two: a quad (in0,out0) (in0,out1) (in1,out1) (in1,out0), split in two.
            const int a = edge_point(id[in[0]], id[out[0]], p[in[0]], p[out[0]]);
            int b = edge_point(id[in[0]], id[out[1]], p[in[0]], p[out[1]]);
            const int c = edge_point(id[in[1]], id[out[1]], p[in[1]], p[out[1]]);
            int d = edge_point(id[in[1]], id[out[0]], p[in[1]], p[out[0]]);
            // With the corners at edge midpoints the normal of (a, b, c) is ¼ (o1−o0)×(i1−i0); the
            // winding is the same for any interpolation parameters in (0, 1).
            const Eigen::Vector3d n = (p[out[1]] - p[out[0]]).cross(p[in[1]] - p[in[0]]);
            const Eigen::Vector3d outward = p[out[0]] + p[out[1]] - p[in[0]] - p[in[1]];
            if (n.dot(outward) < 0) std::swap(b, d);
            tris.emplace_back(a, b, c);
            tris.emplace_back(a, c, d);
          }
        }
      }
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (std::size_t v = 0; v < verts.size(); ++v) m.V.row(static_cast<Eigen::Index>(v)) = verts[v].transpose();
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t t = 0; t < tris.size(); ++t) m.F.row(static_cast<Eigen::Index>(t)) = tris[t].transpose();
  return m;
}

}  // namespace sd
