#pragma once
// What CageDeformer and the sampled deformation share: per-range statistics of moved Gaussians,
// outside/drop bookkeeping, and the binding's basis displacement and key. Private to sd::splat.
#include <sd/core/coords/binding.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>

#include <Eigen/LU>  // determinant

#include <algorithm>
#include <vector>

namespace sd::detail {

inline Eigen::MatrixX3d centres(const Gaussians& g, std::size_t first, std::size_t count) {
  return g.means.middleRows(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(count)).cast<double>();
}

// Per-range statistics of moved Gaussians, merged under a lock.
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
  // Adds the figures of `n` Gaussians handled (this range's `inside` of them inside the rest
  // cage) to `st`: counts by outside mode, moved statistics (the mean over every call's moved
  // Gaussians), inverted.
  void into(DeformStats& st, std::size_t n, Outside outside) const;
};

// Removes the Gaussians whose keep flag is 0 and counts them.
void count_and_drop(Gaussians& g, const std::vector<char>& keep, DeformStats& st);

// Fingerprint of a scene's centres (ties a saved binding to its scene).
std::uint64_t gaussians_fingerprint(const Gaussians& g);

// What a saved binding of `g` to `cage` with `coords` must match.
BindingKey binding_key(const Gaussians& g, const Mesh& cage, Coords coords);

// The binding's basis displacement for `target` (target − rest): vertex moves, then for Green
// coordinates s_j n'_j − n_j per face (stretch factor times deformed normal, minus rest normal).
Eigen::MatrixX3d basis_displacement(const Mesh& cage, const Mesh& target, Coords coords);

}  // namespace sd::detail
