#pragma once
/// \file The rotation part of a deformation's Jacobian: what turns splat SH bands and a field's
/// view directions with a deformed part.
#include <Eigen/Core>

namespace sd {

/// The rotation closest to J (polar decomposition through the SVD; a reflection is turned into
/// the nearest rotation by flipping the weakest singular direction).
Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& J);

}  // namespace sd
