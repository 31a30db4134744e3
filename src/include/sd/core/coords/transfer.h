#pragma once
/// \file Signal transfer through a cage ([cagenet]): CageNet's operator C_VW (Edelstein et al. 2025, [cage-filtering]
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
std::vector<int> transfer_labels(const Mesh& cage, const std::vector<int>& labels, int classes,
                                 const Eigen::MatrixX3d& points, TransferCoords coords = TransferCoords::Mvc);

/// The cage signal (#V × d) whose transfer best matches `values` (N × d) at `points`, with the
/// relative smoothness weight `smoothness` (see the file comment). Throws InvalidInput for
/// mismatched sizes or a negative weight.
Eigen::MatrixXd pool_to_cage(const Mesh& cage, const Eigen::MatrixX3d& points, const Eigen::MatrixXd& values,
                             double smoothness = 1e-3, TransferCoords coords = TransferCoords::Mvc);

/// A harmonic scalar field on a surface mesh ([cotan-laplacian]; a signal easy to compute on a clean cage):
/// Δf = 0 at every free vertex for the cotangent Laplacian (w_ij = ½(cot α + cot β)), f = values[k]
/// at vertex fixed[k]; solved by sparse Cholesky (Eigen's SimplicialLDLT) on the free vertices.
/// The maximum principle holds where the weights are positive (no obtuse angles); on other meshes
/// the field can overshoot its boundary values slightly. Throws InvalidInput for no fixed vertex,
/// an index out of range, mismatched lists, or a free vertex not connected to a fixed one.
Eigen::VectorXd harmonic_field(const Mesh& mesh, const std::vector<int>& fixed, const std::vector<double>& values);

/// A harmonic "height" along `axis`, in [0, 1]: the vertices in the lowest and highest 2 % of the
/// mesh's range along the axis are fixed at their normalized heights (0 at the lowest vertex, 1 at
/// the highest), and so are each component's lowest and highest vertices (a proxy cage of a wild
/// mesh can have several components); the field is harmonic elsewhere, a smooth height that
/// follows the surface's shape rather than the axis.
Eigen::VectorXd harmonic_height(const Mesh& mesh, const Eigen::Vector3d& axis);

/// Labels 0..bands−1 from a field in [0, 1]: floor(bands · f), 1 going to the last band (a
/// segmentation of the cage into bands along the field). Throws InvalidInput for bands < 1.
std::vector<int> field_bands(const Eigen::VectorXd& field, int bands);

}  // namespace sd
