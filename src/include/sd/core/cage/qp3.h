#pragma once
/// \file Exact-active-set solver for the small convex QPs of enveloping edge collapse.
///
///     minimize   ½ xᵀ H x + gᵀ x      over x ∈ ℝ³
///     subject to a_jᵀ x ≥ b_j          for every row a_j of A
///
/// H must be symmetric positive definite (callers regularize singular quadrics). The method is
/// the dual active-set algorithm of Goldfarb and Idnani (1983): it starts from the unconstrained
/// minimum, adds the most violated constraint, and drops constraints whose multipliers would turn
/// negative, so it needs no feasible starting point and detects infeasibility. With three unknowns
/// every linear algebra step is a closed-form 3×3 or smaller solve. It replaces the general QP
/// solver the seed paper used (checked against CGAL's exact QP solver in the tests).
#include <Eigen/Core>

namespace sd {

/// The QP's minimiser and whether the constraints were feasible.
struct Qp3Result {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  bool feasible = false;  ///< false: the constraints have no common point (or no progress was possible)
  int iterations = 0;
  int active = 0;            ///< number of constraints active at the solution (≤ 3)
  double max_violation = 0;  ///< max over j of b_j − a_jᵀx (≤ tolerance when feasible)
};

/// Solves the QP above. `tolerance` is the accepted constraint violation in the units of b
/// (default: 1e-12 · (1 + max |b_j|)). Throws InvalidInput if sizes disagree or H is not
/// positive definite.
Qp3Result solve_qp3(const Eigen::Matrix3d& H, const Eigen::Vector3d& g, const Eigen::Ref<const Eigen::MatrixX3d>& A,
                    const Eigen::Ref<const Eigen::VectorXd>& b, double tolerance = -1);

}  // namespace sd
