#pragma once
/// \file Generalized winding numbers (Jacobson et al. 2013, [winding]): the solid angle a triangle mesh
/// subtends at a point, over 4π. ≈ 1 inside a closed outward mesh, ≈ 0 outside, and a graceful
/// "insideness" for open or messy meshes. Exact formula per triangle (Van Oosterom & Strackee),
/// O(#F) per point; `winding_numbers` runs over many points in parallel.
#include <sd/core/mesh/mesh.h>

namespace sd {

/// Winding number of `mesh` at `p` (1 inside a closed outward mesh, 0 outside).
double winding_number(const Mesh& mesh, const Eigen::Vector3d& p);

/// Winding number at every row of `points` (N×3). For many points (≥ 4096) against a closed mesh
/// (every directed edge matched by its reverse) the value is integer away from the surface: points
/// in grid cells no face comes near take their cell's value (one evaluation per cell, rounded),
/// the others the exact per-point sum — the same values, far fewer solid angles.
Eigen::VectorXd winding_numbers(const Mesh& mesh, const Eigen::Ref<const Eigen::MatrixX3d>& points);

}  // namespace sd
