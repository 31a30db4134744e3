#pragma once
/// \file Small geometric primitives used across the cage builder and metrics.
#include <Eigen/Core>

namespace sd {

/// Closest point on triangle (a, b, c) to p ([ericson] §5.1.5).
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c);

/// Squared distance from p to triangle (a, b, c).
inline double point_triangle_distance_sq(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                         const Eigen::Vector3d& c) {
  return (closest_point_on_triangle(p, a, b, c) - p).squaredNorm();
}

}  // namespace sd
