#pragma once
/// \file The rotation part of a deformation's Jacobian: what turns splat SH bands and a field's
/// view directions with a deformed part.
#include <Eigen/Core>

namespace sd {

/// The rotation closest to J: the polar decomposition's orthogonal factor (Newton's iteration, to
/// ~1e-13; a reflection goes through the SVD and is turned into the nearest rotation by flipping
/// the weakest singular direction).
Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& J);

}  // namespace sd
