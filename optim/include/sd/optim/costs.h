#pragma once
/// \file Ceres cost functions of the cage fit, with analytic Jacobians. Includes Ceres: include
/// it only where Ceres is used (optim/ and its tests), never from a widely included header.
#include <ceres/ceres.h>

#include <Eigen/Core>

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

}  // namespace sd::optim
