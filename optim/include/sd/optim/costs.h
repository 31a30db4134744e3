#pragma once
/// \file Ceres cost functions of the cage fit, with analytic Jacobians. Includes Ceres: include
/// it only where Ceres is used (optim/ and its tests), never from a widely included header.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace sd::optim {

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

class SilhouetteScene;

/// Soft-silhouette residuals of one view: for each chosen pixel p, √w (α_p − M_p) with α_p the
/// render of the scene deformed by the cage, M_p the target mask (0..1); with `huber` > 0 each
/// residual is reshaped so that its square is Huber's ρ(r²) (quadratic up to |r| = huber, linear
/// beyond), the Jacobian scaled to match — a robust loss per pixel inside one residual block.
/// With `sharpness` k > 0, α is first sharpened about ½ (a logistic σ(k(α − ½)) rescaled to keep
/// 0 and 1): binary masks have hard outlines, a splat scene's α soft tails, and plain squares of
/// α − M pull the fit off the outline by those tails.
/// Parameter blocks: the cage's vertices, one block of 3 each, in order.
class SilhouetteCost final : public ceres::CostFunction {
 public:
  SilhouetteCost(SilhouetteScene& scene, int view, std::vector<std::uint32_t> pixels, std::vector<float> mask,
                 double weight = 1, double huber = 0, double sharpness = 0);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  SilhouetteScene& scene_;
  int view_;
  std::vector<std::uint32_t> pixels_;
  std::vector<float> mask_;
  double s_, huber_, sharpness_;
};

}  // namespace sd::optim
