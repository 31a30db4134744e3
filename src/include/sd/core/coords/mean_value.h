#pragma once
/// \file Cage coordinates: 3D mean value coordinates (Ju, Schaefer, Warren 2005, [mvc]) for closed,
/// consistently oriented triangle cages ([mvc]).
///
/// w(x) gives x = Σ w_i v_i with Σ w_i = 1 (linear precision), so any affine map of the cage
/// vertices is reproduced exactly at x. Defined everywhere: inside, on the cage (a vertex gives
/// that vertex's delta, a face its barycentric weights) and outside (the weights extrapolate and
/// some go negative). Evaluation in double with the special cases of [mvc]; the half-angles
/// use θ = 2·atan2(|u_a − u_b|, |u_a + u_b|), equal to 2·asin(|u_a − u_b|/2) but accurate for θ
/// near π (points close to an edge or face).
#include <sd/core/mesh/mesh.h>

#include <string>
#include <vector>

namespace sd {

using WeightMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Mean value coordinates of a fixed cage, with their exact gradients when asked.
///
/// Per face, m = ½ Σ_edges θ_e N_e is the integral of the unit normal over the face's spherical
/// triangle and the unnormalized weights solve Σ_k ŵ_k (v_k − x) = m; with P = [v_k − x],
/// ∇ŵ = P⁻¹ (Dm + (Σ_k ŵ_k) I), and Dm follows from ∇θ_e = (N×u_a)/d_a + (u_b×N)/d_b and
/// ∂N_e = (I − N Nᵀ) ∂(p_a×p_b)/|p_a×p_b| (differentiated exactly, not by finite differences).
/// Edge terms are computed once per edge and shared by its two faces. At a cage vertex or on a
/// face the weights are the special cases and the gradient is a central difference at
/// 1e-7 · cage size (the coordinates are only C⁰ there). Far outside, the faces' signed
/// contributions cancel (Σ|ŵ| ≫ |Σŵ|) and double loses digits in proportion; when more than
/// four would be lost the point is recomputed in extended precision (long double), which keeps
/// linear precision near 1e-11 there.
class MvcEvaluator {
 public:
  /// Checks the cage (check_cage, naming `what`).
  explicit MvcEvaluator(const Mesh& cage, const std::string& what = "cage");
  const Mesh& cage() const { return cage_; }
  Eigen::Index vertices() const { return cage_.V.rows(); }
  double scale() const { return scale_; }

  /// Per-thread scratch space, reused across calls.
  struct Scratch {
    std::vector<double> work;
    std::vector<long double> work_ext;  // extended-precision retry (far outside)
  };

  /// Weights w[0..#V) and, when `grad` is not null, ∇w_i in grad[3i..3i+3). When `classify`
  /// is set, returns 1 inside the cage, 0 outside, ½ on it (the sign of Σŵ = ∫ Σ ±1/r over
  /// directions, alternating crossings: positive exactly when x is inside a closed outward cage,
  /// so no separate winding number is needed); else 0.
  double evaluate(const Eigen::Vector3d& x, double* w, double* grad, Scratch& s, bool classify = false) const;

 private:
  template <class T>
  int run(const Eigen::Vector3d& x, double* w, double* grad, std::vector<T>& work, bool winding, double& omega) const;
  Mesh cage_;
  double scale_ = 0;
  Eigen::MatrixX2i edges_;                           // canonical (a < b)
  Eigen::Matrix<int, Eigen::Dynamic, 3> face_edge_;  // edge opposite corner k
  Eigen::Matrix<signed char, Eigen::Dynamic, 3> face_sign_;
};

/// Mean value coordinates of every row of `points` (N×3): N×#V, rows in parallel. Checks the cage.
WeightMatrix mean_value_coordinates(const Mesh& cage, const Eigen::Ref<const Eigen::MatrixX3d>& points);

/// The Jacobian of the cage map x ↦ Σ w_i(x) t_i at x (t: the target cage's vertices, #V×3),
/// from the exact weight gradients.
Eigen::Matrix3d mvc_jacobian(const MvcEvaluator& mvc, const Eigen::MatrixX3d& target, const Eigen::Vector3d& x);

}  // namespace sd
