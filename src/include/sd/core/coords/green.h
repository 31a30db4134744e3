#pragma once
/// \file Green coordinates (Lipman, Levin, Cohen-Or 2008, [green]) for closed, outward triangle cages:
///     x' = Σ_i φ_i(x) v'_i + Σ_j ψ_j(x) s_j n'_j,
/// φ_i = Σ_{faces t ∋ i} ∫_t Γ_i ∂G/∂n dσ (Γ_i the linear hat function), ψ_j = −∫_{t_j} G dσ,
/// G(ξ, x) = −1/(4π|ξ − x|), n'_j the deformed face normals and s_j the stretch factors. Unlike mean
/// value coordinates they reproduce similarities (not general affine maps) and keep details
/// conformal, the "shape-preserving" option.
///
/// Evaluation in closed form, derived from the divergence theorem in each face's plane (h the
/// height of x over the face, ν_e the in-plane outward edge normals, d_e = (a_e − x)·ν_e,
/// L_e = ∫_e dl/r, Ω the signed solid angle):
///     ψ_j = (Σ_e d_e L_e − |h| |Ω|) / 4π,
///     ∫_t ∂G/∂n (ξ − x) dσ = h · u,  u = (Ω n − Σ_e ν_e L_e) / 4π = ∇ψ_j,
/// and the three φ's of a face are h·u in the basis of its vertices v_l − x: φ_l = (p_{l+1}×p_{l+2})·u / 2A,
/// h divided out analytically, so faces seen edge-on need no special case. Σφ_i is the winding
/// number (1 inside). Defined inside the cage; outside, linear reproduction does not hold.
#include <sd/core/mesh/mesh.h>

#include <string>
#include <vector>

namespace sd {

/// Green coordinates of a fixed cage at any point inside it.
class GreenEvaluator {
 public:
  /// Checks the cage (closed, manifold, outward; naming `what`).
  explicit GreenEvaluator(const Mesh& cage, const std::string& what = "cage");
  const Mesh& cage() const { return cage_; }
  Eigen::Index vertices() const { return cage_.V.rows(); }
  Eigen::Index faces() const { return cage_.F.rows(); }
  double scale() const { return scale_; }

  struct Scratch {
    std::vector<double> edge;  // per edge: L_e
  };
  /// φ (#V values) and ψ (#F values) at x. Returns Σφ (the winding number: 1 inside, 0 outside).
  double evaluate(const Eigen::Vector3d& x, double* phi, double* psi, Scratch& s) const;

  /// Outward unit normals of a cage's faces (#F×3).
  static Eigen::MatrixX3d normals(const Mesh& cage);
  /// Stretch factors s_j = ‖(u', v')‖ / (√8 · area_j), ‖(u',v')‖² = |u'|²|v|² − 2(u'·v')(u·v) + |v'|²|u|²
  /// with u, v the rest and u', v' the target edge vectors of face j (1 for a rigid face, λ for a
  /// face scaled by λ).
  static Eigen::VectorXd stretch(const Mesh& rest, const Mesh& target);

 private:
  Mesh cage_;
  double scale_ = 0;
  Eigen::MatrixX2i edges_;
  Eigen::Matrix<int, Eigen::Dynamic, 3> face_edge_;  // edge from corner k to corner k+1
  Eigen::MatrixX3d n_;                               // unit normals
  Eigen::VectorXd area2_;                            // twice the areas
  std::vector<Eigen::Matrix3d> nu_;                  // per face: in-plane outward edge normals (columns)
};

}  // namespace sd
