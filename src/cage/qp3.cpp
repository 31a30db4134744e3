// Goldfarb–Idnani dual active-set method specialised to three unknowns. Notation follows the
// paper: x primal point, u multipliers of the active set N (columns a_i), n⁺ the normal of the
// constraint being added, z the primal step direction, r the dual step direction.
#include <sd/core/cage/qp3.h>
#include <sd/core/error.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <vector>

namespace sd {

Qp3Result solve_qp3(const Eigen::Matrix3d& H, const Eigen::Vector3d& g, const Eigen::Ref<const Eigen::MatrixX3d>& A,
                    const Eigen::Ref<const Eigen::VectorXd>& b, double tolerance) {
  const Eigen::Index m = A.rows();
  if (b.size() != m) throw InvalidInput("solve_qp3: A and b have different numbers of rows");
  const Eigen::LLT<Eigen::Matrix3d> llt(H);
  if (llt.info() != Eigen::Success) throw InvalidInput("solve_qp3: H is not positive definite");
  const Eigen::Matrix3d Hinv = llt.solve(Eigen::Matrix3d::Identity());
  if (tolerance < 0) tolerance = 1e-12 * (1.0 + (m ? b.cwiseAbs().maxCoeff() : 0.0));

  Qp3Result res;
  res.x = -Hinv * g;
  int act[3];   // active constraint indices
  double u[4];  // their multipliers (+ one slot for the constraint being added)
  int na = 0;
  // Scale of each constraint normal, so "most violated" compares distances, not raw values.
  // Small problems (every collapse's: about a dozen rows) keep this on the stack.
  double inv_norm_small[64];
  std::vector<double> inv_norm_large;
  double* inv_norm_data = inv_norm_small;
  if (m > 64) {
    inv_norm_large.resize(static_cast<std::size_t>(m));
    inv_norm_data = inv_norm_large.data();
  }
  Eigen::Map<Eigen::VectorXd> inv_norm(inv_norm_data, m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const double nrm = A.row(j).norm();
    inv_norm(j) = nrm > 0 ? 1.0 / nrm : 0.0;
  }
  const int max_iter = 50 + 10 * static_cast<int>(m);
  for (res.iterations = 0; res.iterations < max_iter; ++res.iterations) {
    // Step 1: most violated constraint (by distance).
    int p = -1;
    double worst = 0;
    for (Eigen::Index j = 0; j < m; ++j) {
      const double viol = (b(j) - A.row(j).dot(res.x));
      if (viol > tolerance && viol * inv_norm(j) > worst) {
        bool is_active = false;
        for (int k = 0; k < na; ++k) is_active |= act[k] == j;
        if (is_active) continue;
        worst = viol * inv_norm(j);
        p = static_cast<int>(j);
      }
    }
    if (p < 0) {
      res.feasible = true;
      break;
    }
    if (inv_norm(p) == 0) return res;  // 0·x ≥ b > 0: infeasible
    const Eigen::Vector3d np = A.row(p).transpose();
    double up = 0;  // multiplier of p while it is being added
    // Step 2: move until p becomes active (full step) or an active constraint must be dropped.
    for (int inner = 0; inner < 20; ++inner, ++res.iterations) {
      Eigen::Vector3d z;
      Eigen::Vector3d r = Eigen::Vector3d::Zero();
      if (na == 0) {
        z = Hinv * np;
      } else {
        // At most three active normals: fixed-capacity matrices, no heap allocation.
        using Cols = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, 3>;
        using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, 3, 3>;
        using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, 3, 1>;
        Cols N(3, na);
        for (int k = 0; k < na; ++k) N.col(k) = A.row(act[k]).transpose();
        const Small M = N.transpose() * Hinv * N;  // na×na, nonsingular by construction
        const SmallVec rr = Eigen::FullPivLU<Small>(M).solve(SmallVec(N.transpose() * Hinv * np));
        for (int k = 0; k < na; ++k) r(k) = rr(k);
        z = Hinv * (np - N * rr);
      }
      // Partial (dual) step length: an active multiplier reaching zero.
      double t1 = std::numeric_limits<double>::infinity();
      int drop = -1;
      for (int k = 0; k < na; ++k)
        if (r(k) > 1e-14 && u[k] / r(k) < t1) {
          t1 = u[k] / r(k);
          drop = k;
        }
      // Full step length: constraint p becomes active.
      const double znp = z.dot(np);
      const double scale = np.squaredNorm() * Hinv.norm();
      double t2 = std::numeric_limits<double>::infinity();
      if (znp > 1e-13 * scale) t2 = (b(p) - np.dot(res.x)) / znp;
      if (!std::isfinite(t1) && !std::isfinite(t2)) {
        res.max_violation = b(p) - np.dot(res.x);
        return res;  // infeasible
      }
      if (!std::isfinite(t2)) {
        // n⁺ depends on the active normals: only the multipliers move; drop a constraint.
        for (int k = 0; k < na; ++k) u[k] -= t1 * r(k);
        up += t1;
        for (int k = drop; k + 1 < na; ++k) {
          act[k] = act[k + 1];
          u[k] = u[k + 1];
        }
        --na;
        continue;
      }
      const double t = std::min(t1, t2);
      res.x += t * z;
      for (int k = 0; k < na; ++k) u[k] -= t * r(k);
      up += t;
      if (t == t2) {         // full step: p joins the active set
        if (na == 3) break;  // cannot happen with independent normals; guard anyway
        act[na] = p;
        u[na] = up;
        ++na;
        break;
      }
      // Partial step: drop the blocking constraint and try again with p.
      for (int k = drop; k + 1 < na; ++k) {
        act[k] = act[k + 1];
        u[k] = u[k + 1];
      }
      --na;
    }
  }
  res.active = na;
  res.max_violation = 0;
  for (Eigen::Index j = 0; j < m; ++j) res.max_violation = std::max(res.max_violation, b(j) - A.row(j).dot(res.x));
  if (res.max_violation > tolerance) res.feasible = false;
  return res;
}

}  // namespace sd
