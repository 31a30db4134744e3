#pragma once
/// \file Signal transfer through a cage: CageNet's operator C_VW (Edelstein et al. 2025, seed 001
/// §5). A signal known at the cage's vertices (scalars, vectors, one-hot labels) is carried to any
/// points — a broken "wild" mesh's vertices, a splat scene's centres — by generalized barycentric
/// coordinates, (C)_ij = λ_j(p_i), and a signal known at the points is pooled back onto the cage.
///
///  - MVC: Σ_j λ_j = 1 and Σ_j λ_j v_j = p, so constant and linear signals are reproduced exactly,
///    inside and outside the cage (outside the weights extrapolate).
///  - Green: the vertex part φ of Green coordinates; Σ φ_j = 1 inside (constants reproduced),
///    0 outside (the signal fades to 0 there); linear signals are not reproduced (the face terms
///    ψ carry part of the position).
///  - Pooling solves min_X ‖C X − S‖² + μ' ‖L X‖², L the cage's uniform graph Laplacian and
///    μ' = μ · tr(CᵀC) / tr(LᵀL) (μ is relative, so it does not depend on point count or scale);
///    the #V × #V normal equations by Cholesky (LDLT).
#include <sd/core/mesh/mesh.h>

#include <Eigen/Core>

#include <vector>

namespace sd {

enum class TransferCoords { Mvc, Green };

/// C S: the cage signal `signal` (#V × d) at every row of `points` (N × 3), rows in parallel.
/// Throws InvalidInput for a cage that is not closed, manifold and outward, or a signal with
/// another row count than the cage's vertices.
Eigen::MatrixXd transfer_to_points(const Mesh& cage, const Eigen::MatrixXd& signal, const Eigen::MatrixX3d& points,
                                   TransferCoords coords = TransferCoords::Mvc);

/// Labels 0..classes−1 per cage vertex carried as one-hot vectors, each point taking the label of
/// largest weight (argmax; ties to the lower label).
std::vector<int> transfer_labels(const Mesh& cage, const std::vector<int>& labels, int classes, const Eigen::MatrixX3d& points,
                                 TransferCoords coords = TransferCoords::Mvc);

/// The cage signal (#V × d) whose transfer best matches `values` (N × d) at `points`, with the
/// relative smoothness weight `smoothness` (see the file comment). Throws InvalidInput for
/// mismatched sizes or a negative weight.
Eigen::MatrixXd pool_to_cage(const Mesh& cage, const Eigen::MatrixX3d& points, const Eigen::MatrixXd& values,
                             double smoothness = 1e-3, TransferCoords coords = TransferCoords::Mvc);

}  // namespace sd
