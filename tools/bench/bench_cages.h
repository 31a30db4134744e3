#pragma once
// What the deformation benchmarks share: the edit they measure.
#include <sd/core/cage/edit.h>
#include <sd/core/mesh/mesh.h>

#include <vector>

namespace sd::bench {

/// A bend of the part of the cage beyond its middle along the longest axis, about a perpendicular axis.
inline Mesh bent(const Mesh& cage, double degrees) {
  const Eigen::Vector3d lo = cage.V.colwise().minCoeff(), hi = cage.V.colwise().maxCoeff(), ext = hi - lo;
  int a = 0;
  for (int k = 1; k < 3; ++k)
    if (ext(k) > ext(a)) a = k;
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  std::vector<bool> region(static_cast<std::size_t>(cage.V.rows()));
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) region[static_cast<std::size_t>(i)] = cage.V(i, a) >= c(a);
  CageEdit e;
  e.op = EditOp::Bend;
  e.along = Eigen::Vector3d::Unit(a);
  e.axis = Eigen::Vector3d::Unit((a + 1) % 3);
  e.center = c;
  e.angle_deg = degrees;
  return edit_cage(cage, region, e).cage;
}

}  // namespace sd::bench
