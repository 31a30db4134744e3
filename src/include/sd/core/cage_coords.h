#pragma once
/// \file Cage coordinates: 3D mean value coordinates (Ju, Schaefer, Warren 2005) for closed,
/// consistently oriented triangle cages (REFERENCE §6).
///
/// w(x) gives x = Σ w_i v_i with Σ w_i = 1 (linear precision), so any affine map of the cage
/// vertices is reproduced exactly at x. Defined everywhere: inside, on the cage (a vertex gives
/// that vertex's delta, a face its barycentric weights) and outside (the weights extrapolate and
/// some go negative). Evaluation in double with the special cases of REFERENCE §6; the half-angles
/// use θ = 2·atan2(|u_a − u_b|, |u_a + u_b|), equal to 2·asin(|u_a − u_b|/2) but accurate for θ
/// near π (points close to an edge or face).
#include <sd/core/mesh.h>

#include <string>

namespace sd {

using WeightMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Checks that `cage` is a closed, manifold, consistently oriented triangle mesh with positive
/// volume and no degenerate faces; throws InvalidInput naming `what` otherwise.
void check_cage(const Mesh& cage, const std::string& what = "cage");

/// Mean value coordinates of one point (`w` resized to #V). The cage is not checked (see
/// check_cage); `scale` is the cage's size for the special-case tolerances (0: computed).
void mean_value_coordinates(const Mesh& cage, const Eigen::Vector3d& x, Eigen::VectorXd& w, double scale = 0);

/// Mean value coordinates of every row of `points` (N×3): N×#V, rows in parallel. Checks the cage.
WeightMatrix mean_value_coordinates(const Mesh& cage, const Eigen::Ref<const Eigen::MatrixX3d>& points);

}  // namespace sd
