#include <sd/core/coords/rotation.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace sd {

namespace {
// The SVD route: U Vᵀ, a reflection turned into a rotation by flipping the weakest direction.
Eigen::Matrix3d polar_by_svd(const Eigen::Matrix3d& J) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);  // weakest direction
  return U * V.transpose();
}
}  // namespace

Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& J) {
  // Newton's iteration X ← (γX + X⁻ᵀ/γ)/2 (Higham), γ = (‖X⁻¹‖/‖X‖)^½ its Frobenius scaling:
  // quadratic convergence to the orthogonal polar factor, which is a rotation when det J > 0 —
  // 4–6 steps for the Jacobians of cage edits, a sixth of a 3×3 SVD's time (deformbench's
  // transport figures). Reflections, near-singular and non-finite J take the SVD.
  const double scale = J.cwiseAbs().maxCoeff();
  if (!(scale > 0) || !std::isfinite(scale)) return polar_by_svd(J);
  Eigen::Matrix3d X = J / scale;
  for (int step = 0; step < 30; ++step) {
    const Eigen::Vector3d c0 = X.col(1).cross(X.col(2)), c1 = X.col(2).cross(X.col(0)), c2 = X.col(0).cross(X.col(1));
    const double det = X.col(0).dot(c0);
    if (!(det > 1e-12)) return polar_by_svd(J);  // a reflection or (nearly) singular
    Eigen::Matrix3d inv_t;                       // X⁻ᵀ = cofactors / det
    inv_t.col(0) = c0 / det, inv_t.col(1) = c1 / det, inv_t.col(2) = c2 / det;
    const double gamma = step < 8 ? std::sqrt(std::sqrt(inv_t.squaredNorm() / X.squaredNorm())) : 1.0;
    const Eigen::Matrix3d next = 0.5 * (gamma * X + inv_t / gamma);
    const double change = (next - X).squaredNorm();
    X = next;
    if (change < 1e-16) return X;  // ‖ΔX‖ ≤ 1e-8: quadratic convergence, X is within ~1e-16
  }
  return polar_by_svd(J);
}

}  // namespace sd
