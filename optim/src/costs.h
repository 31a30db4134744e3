#pragma once
/// \file Ceres cost functions of the cage fit, with analytic Jacobians. Includes Ceres: include
/// it only where Ceres is used (optim/ and its tests), never from a widely included header.
#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>
#include <sd/optim/boundary.h>
#include <sd/splat/camera.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace sd {

/// One ARAP term (arap.h) as a residual: √w ((v_i − v_j) − R(q_i)(v⁰_i − v⁰_j)), three values.
/// Parameter blocks: v_i (3), v_j (3), q_i (4: w, x, y, z, Ceres' order, a unit quaternion on
/// ceres::QuaternionManifold).
class ArapEdgeCost final : public ceres::SizedCostFunction<3, 3, 3, 4> {
 public:
  ArapEdgeCost(const Eigen::Vector3d& rest_edge, double weight) : e_(rest_edge), s_(std::sqrt(weight)) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d e_;
  double s_;
};

/// The Laplacian term of one vertex: √w (d_i − (1/|N(i)|) Σ_{j∈N(i)} d_j) with d = v − v⁰, the
/// displacement's departure from its neighbours' mean (uniform weights): it keeps the fit's
/// displacement smooth over the cage, translations and all, where ARAP allows any rotation.
/// Parameter blocks: v_i then its neighbours' vertices (3 each).
class LaplacianCost final : public ceres::CostFunction {
 public:
  LaplacianCost(const Eigen::Vector3d& rest_i, std::vector<Eigen::Vector3d> rest_neighbours, double weight);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d x_;
  std::vector<Eigen::Vector3d> n_;
  double s_;
};

/// A vertex's displacement along one direction: √w (v − v⁰)·a, one residual. With one view (a
/// sketch) a is that view's axis: a single outline says nothing of depth, so the fit is asked
/// to move the cage within the image plane.
class AxisDisplacementCost final : public ceres::SizedCostFunction<1, 3> {
 public:
  AxisDisplacementCost(const Eigen::Vector3d& rest, const Eigen::Vector3d& axis, double weight)
      : x_(rest), a_(std::sqrt(weight) * axis) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    residuals[0] = a_.dot(Eigen::Map<const Eigen::Vector3d>(parameters[0]) - x_);
    if (jacobians && jacobians[0])
      for (int k = 0; k < 3; ++k) jacobians[0][k] = a_(k);
    return true;
  }

 private:
  Eigen::Vector3d x_, a_;
};

class SilhouetteScene;

/// Keeps the cage from turning the scene inside out: for sampled Gaussians k the deformation
/// gradient J_k = I + Σ_j (v_j − v⁰_j) ∇c_j(x_k)ᵀ (mean value coordinates at the rest centre), and a
/// residual √w (τ − det J_k) wherever det J_k < τ (0 above: a one-sided quadratic penalty, C¹), so
/// the fit pays for flattening a region long before it folds (det J = 0). Parameter blocks: the
/// cage's vertices, in order.
class InversionCost final : public ceres::CostFunction {
 public:
  InversionCost(SilhouetteScene& scene, const std::vector<std::uint32_t>& gaussians, double weight, double tau = 0.2);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::MatrixX3d rest_cage_;
  std::vector<Eigen::MatrixX3d> grad_;  // per sample: V × 3, ∇c_j
  double s_, tau_;
};

/// α sharpened about ½ by σ(k(α − ½)), rescaled to map 0 → 0 and 1 → 1 (k = 0: α itself); its
/// derivative in `derivative` when given. What SilhouetteCost compares with the mask.
inline double sharpened_alpha(double a, double k, double* derivative = nullptr) {
  if (k <= 0) {
    if (derivative) *derivative = 1;
    return a;
  }
  const double lo = 1 / (1 + std::exp(k / 2)), hi = 1 / (1 + std::exp(-k / 2));
  const double sg = 1 / (1 + std::exp(-k * (a - 0.5)));
  if (derivative) *derivative = k * sg * (1 - sg) / (hi - lo);
  return (sg - lo) / (hi - lo);
}

/// Soft-silhouette residuals of one view: for each chosen pixel p, √w (α_p − M_p) with α_p the
/// render of the scene deformed by the cage, M_p the target mask (0..1); with `huber` > 0 each
/// residual is reshaped so that its square is Huber's ρ(r²) (quadratic up to |r| = huber, linear
/// beyond), the Jacobian scaled to match — a robust loss per pixel inside one residual block.
/// With `cauchy` c > 0 instead, its square is Cauchy's ρ(r²) = c² log(1 + r²/c²) (which weighs
/// large disagreements, e.g. a mask's painted-over detail, less still). With `sharpness` k > 0, α
/// is first sharpened about ½ (a logistic σ(k(α − ½)) rescaled to keep 0 and 1): binary masks have
/// hard outlines, a splat scene's α soft tails, and plain squares of α − M pull the fit off the
/// outline by those tails. `pixel_weights`, when not empty (one per pixel, ≥ 0), multiply each
/// pixel's squared residual (e.g. more weight near the mask's outline: CageFitOptions::edge_weight).
/// Parameter blocks: the cage's vertices, one block of 3 each, in order.
class SilhouetteCost final : public ceres::CostFunction {
 public:
  SilhouetteCost(SilhouetteScene& scene, int view, std::vector<std::uint32_t> pixels, std::vector<float> mask,
                 double weight = 1, double huber = 0, double sharpness = 0, double cauchy = 0,
                 std::vector<float> pixel_weights = {});
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  SilhouetteScene& scene_;
  int view_;
  std::vector<std::uint32_t> pixels_;
  std::vector<float> mask_;
  double s_, huber_, sharpness_, cauchy_;
  std::vector<float> w_;  // per pixel (empty: 1)
};

/// Boundary residuals of one view: for each rim point k (boundary.h), √w (D(π(μ_k)) − o_k) with
/// D the mask's signed distance field (bicubic, ceres::BiCubicInterpolator on ceres::Grid2D), π
/// the camera's projection, μ_k = x_k + Σ_j c_j(x_k)(v_j − v⁰_j) the rim Gaussian's centre moved by
/// the cage and o_k its distance from the outline it had in the render it was picked from. With
/// `huber` > 0 (pixels) each residual is reshaped as SilhouetteCost does. A point behind the
/// camera scores zero. Parameter blocks: the cage's vertices, one block of 3 each, in order.
class BoundaryCost final : public ceres::CostFunction {
 public:
  BoundaryCost(SilhouetteScene& scene, int view, const std::vector<RimPoint>& rim, DistanceField mask_field,
               double weight = 1, double huber = 0);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Camera cam_;
  Eigen::MatrixX3d rest_cage_;
  Eigen::MatrixX3d x_;  // rest centres of the rim points
  Eigen::MatrixXd c_;   // rim points × vertices: mean value coordinates
  std::vector<double> offset_;
  DistanceField field_;
  std::unique_ptr<ceres::Grid2D<double, 1>> grid_;  // over field_.values
  std::unique_ptr<ceres::BiCubicInterpolator<ceres::Grid2D<double, 1>>> interp_;
  double s_, huber_;
};

}  // namespace sd
