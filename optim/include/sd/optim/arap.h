#pragma once
/// \file As-rigid-as-possible regularisation of a cage (Sorkine & Alexa 2007): the energy
///   E = Σ_i Σ_{j ∈ N(i)} w_ij ‖(v_i − v_j) − R_i (v⁰_i − v⁰_j)‖²
/// of a deformed cage v against its rest v⁰, each vertex with its own rotation R_i, and edge
/// weights uniform (1) or cotangent (½(cot α + cot β) of the angles opposite the edge, clamped at
/// 0 where obtuse triangles make them negative). This header is free of Ceres; the Ceres cost of
/// one term is in optim/src/costs.h (private: Ceres stays out of the installed headers).
#include <sd/core/mesh/mesh.h>

#include <Eigen/Core>
#include <vector>

namespace sd {

enum class EdgeWeights { Uniform, Cotangent };

/// One directed edge term of the energy: vertex i, its neighbour j, and w_ij.
struct ArapEdge {
  int i = 0, j = 0;
  double weight = 1;
};

/// Both directions of every edge of `rest` with their weights (InvalidInput for an empty cage or
/// a face with a repeated vertex).
std::vector<ArapEdge> arap_edges(const Mesh& rest, EdgeWeights weights);

/// The best rotation of every vertex for `deformed` (the ARAP local step: the rotation of the
/// polar decomposition of Σ_j w_ij e'_ij e⁰_ijᵀ).
std::vector<Eigen::Matrix3d> arap_rotations(const Mesh& rest, const Mesh& deformed, const std::vector<ArapEdge>& edges);

/// E with the best rotations: 0 for any rigid motion of the rest cage.
double arap_energy(const Mesh& rest, const Mesh& deformed, const std::vector<ArapEdge>& edges);

}  // namespace sd
