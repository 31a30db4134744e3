#pragma once
// Nearest-face candidates of a fixed mesh on a grid, for the texture transfer's per-vertex
// nearest cage triangle (internal to src/texture). For each cell with centre c and half-diagonal
// h, the faces within D(c) + 2h of c, D(c) the distance from c to the mesh: for any point p of the
// cell the nearest face f* has d(c, f*) ≤ d(p, f*) + h ≤ d(p, f_c) + h ≤ D(c) + 2h, so the list
// holds it and a query is exact. Cells deep inside or far outside, whose lists would be long,
// answer through the MeshIndex instead. Built once per cage (in parallel).
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/spatial.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace sd::detail {

class NearGrid {
 public:
  static constexpr int kMaxCandidates = 24;

  NearGrid(const Mesh& mesh, const MeshIndex& index, int resolution) : mesh_(mesh), index_(index) {
    lo_ = mesh.V.colwise().minCoeff().transpose();
    Eigen::Vector3d hi = mesh.V.colwise().maxCoeff().transpose();
    const double pad = 0.05 * (hi - lo_).norm() + 1e-12;
    lo_.array() -= pad, hi.array() += pad;
    cell_ = (hi - lo_).maxCoeff() / resolution;
    for (int k = 0; k < 3; ++k) n_[k] = std::max(1, static_cast<int>(std::ceil((hi(k) - lo_(k)) / cell_)));
    const std::size_t cells = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];
    std::vector<std::vector<int>> lists(cells);
    const double h = 0.5 * std::sqrt(3.0) * cell_;
    // Cells farther than `deep` from the mesh would hold long lists: they answer through the
    // index. Blocks of 4³ cells are tested first, so most far cells cost one query per block.
    const double deep = 4 * h;
    constexpr int B = 4;
    const int nb[3] = {(n_[0] + B - 1) / B, (n_[1] + B - 1) / B, (n_[2] + B - 1) / B};
    const std::size_t blocks = static_cast<std::size_t>(nb[0]) * nb[1] * nb[2];
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 4), [&](const tbb::blocked_range<std::size_t>& r) {
      std::vector<int> near;
      for (std::size_t bi = r.begin(); bi != r.end(); ++bi) {
        const int bx = static_cast<int>(bi % nb[0]), by = static_cast<int>((bi / nb[0]) % nb[1]),
                  bz = static_cast<int>(bi / (static_cast<std::size_t>(nb[0]) * nb[1]));
        const Eigen::Vector3d bc = lo_ + cell_ * B * Eigen::Vector3d(bx + 0.5, by + 0.5, bz + 0.5);
        const bool far = index.closest_point(bc).distance - B * h > deep;
        for (int z = bz * B; z < std::min(n_[2], (bz + 1) * B); ++z)
          for (int y = by * B; y < std::min(n_[1], (by + 1) * B); ++y)
            for (int x = bx * B; x < std::min(n_[0], (bx + 1) * B); ++x) {
              const std::size_t i = (static_cast<std::size_t>(z) * n_[1] + y) * n_[0] + x;
              std::vector<int>& out = lists[i];
              if (far) {
                out.assign(1, -1);
                continue;
              }
              const Eigen::Vector3d c = centre(i);
              const double dist = index.closest_point(c).distance;
              if (dist > deep) {
                out.assign(1, -1);
                continue;
              }
              const double reach = dist + 2 * h;
              near.clear();
              index.faces_near(c, reach, near);
              for (const int f : near)
                if (std::sqrt(point_triangle_distance_sq(c, mesh.V.row(mesh.F(f, 0)), mesh.V.row(mesh.F(f, 1)),
                                                         mesh.V.row(mesh.F(f, 2)))) <= reach * (1 + 1e-12) + 1e-12) {
                  out.push_back(f);
                  if (out.size() > kMaxCandidates) break;
                }
              if (out.size() > kMaxCandidates) out.assign(1, -1);  // through the index
            }
      }
    });
    start_.assign(cells + 1, 0);
    for (std::size_t i = 0; i < cells; ++i) start_[i + 1] = start_[i] + static_cast<int>(lists[i].size());
    faces_.resize(static_cast<std::size_t>(start_[cells]));
    for (std::size_t i = 0; i < cells; ++i) std::copy(lists[i].begin(), lists[i].end(), faces_.begin() + start_[i]);
  }

  MeshIndex::Closest closest(const Eigen::Vector3d& p, int hint) const {
    int ijk[3];
    for (int k = 0; k < 3; ++k) {
      const double x = (p(k) - lo_(k)) / cell_;
      if (!(x >= 0 && x < n_[k])) return index_.closest_point(p, hint);
      ijk[k] = static_cast<int>(x);
    }
    const std::size_t cell = (static_cast<std::size_t>(ijk[2]) * n_[1] + ijk[1]) * n_[0] + ijk[0];
    const int b = start_[cell], e = start_[cell + 1];
    if (e - b == 1 && faces_[static_cast<std::size_t>(b)] < 0) return index_.closest_point(p, hint);
    MeshIndex::Closest best;
    for (int i = b; i < e; ++i) {
      const int f = faces_[static_cast<std::size_t>(i)];
      const Eigen::Vector3d q = closest_point_on_triangle(p, mesh_.V.row(mesh_.F(f, 0)), mesh_.V.row(mesh_.F(f, 1)),
                                                          mesh_.V.row(mesh_.F(f, 2)));
      const double d = (q - p).norm();
      if (d < best.distance) best = {q, f, d};
    }
    return best;
  }

 private:
  Eigen::Vector3d centre(std::size_t i) const {
    const int x = static_cast<int>(i % n_[0]), y = static_cast<int>((i / n_[0]) % n_[1]),
              z = static_cast<int>(i / (static_cast<std::size_t>(n_[0]) * n_[1]));
    return lo_ + cell_ * Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5);
  }

  const Mesh& mesh_;
  const MeshIndex& index_;
  Eigen::Vector3d lo_;
  double cell_ = 1;
  int n_[3] = {1, 1, 1};
  std::vector<int> start_, faces_;
};

}  // namespace sd::detail
