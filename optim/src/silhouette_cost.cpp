#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/optim/silhouette_fit.h>

#include <Eigen/LU>
#include <cmath>
#include <string>

#include "costs.h"

namespace sd {

SilhouetteCost::SilhouetteCost(SilhouetteScene& scene, int view, std::vector<std::uint32_t> pixels,
                               std::vector<float> mask, double weight, double huber, double sharpness, double cauchy,
                               std::vector<float> pixel_weights)
    : scene_(scene),
      view_(view),
      pixels_(std::move(pixels)),
      mask_(std::move(mask)),
      s_(std::sqrt(weight)),
      huber_(huber),
      sharpness_(sharpness),
      cauchy_(cauchy),
      w_(std::move(pixel_weights)) {
  if (pixels_.size() != mask_.size())
    throw InvalidInput("silhouette cost: " + std::to_string(mask_.size()) + " mask values for " +
                       std::to_string(pixels_.size()) + " pixels");
  if (!w_.empty() && w_.size() != pixels_.size())
    throw InvalidInput("silhouette cost: " + std::to_string(w_.size()) + " pixel weights for " +
                       std::to_string(pixels_.size()) + " pixels");
  for (float w : w_)
    if (!(w >= 0 && std::isfinite(w))) throw InvalidInput("silhouette cost: a pixel weight is negative or not finite");
  if (huber_ > 0 && cauchy_ > 0) throw InvalidInput("silhouette cost: Huber or Cauchy, not both");
  if (pixels_.empty()) throw InvalidInput("silhouette cost: no pixels");
  set_num_residuals(static_cast<int>(pixels_.size()));
  for (Eigen::Index v = 0; v < scene.rest_cage().V.rows(); ++v) mutable_parameter_block_sizes()->push_back(3);
}

bool SilhouetteCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Index V = scene_.rest_cage().V.rows();
  Eigen::MatrixX3d verts(V, 3);
  for (Eigen::Index j = 0; j < V; ++j)
    for (int k = 0; k < 3; ++k) verts(j, k) = parameters[j][k];
  bool want_j = false;
  if (jacobians)
    for (Eigen::Index j = 0; j < V; ++j) want_j = want_j || jacobians[j] != nullptr;
  std::vector<float> alpha;
  Eigen::MatrixXd J;
  scene_.evaluate(verts, view_, pixels_, alpha, want_j ? &J : nullptr);
  const std::size_t n = pixels_.size();
  std::vector<double> scale(n);
  for (std::size_t p = 0; p < n; ++p) {
    // (Sharpened: the outline at α = ½ kept, the soft tails of the splats' edges, which binary
    // masks do not have, made steep on both sides alike.)
    double da = 1;
    const double a = sharpened_alpha(alpha[p], sharpness_, &da);
    const double r = a - double(mask_[p]);
    const double sw = w_.empty() ? s_ : s_ * std::sqrt(double(w_[p]));
    scale[p] = sw * da;
    double out = sw * r;
    if (huber_ > 0 && std::abs(r) > huber_) {
      // Beyond δ: r̃² = ρ(r²) = 2δ|r| − δ², r̃ = sign(r)·√(2δ|r| − δ²), dr̃/dr = δ/|r̃|.
      const double rt = std::sqrt(2 * huber_ * std::abs(r) - huber_ * huber_);
      out = sw * (r > 0 ? rt : -rt);
      scale[p] *= huber_ / rt;
    } else if (cauchy_ > 0 && std::abs(r) > 1e-8 * cauchy_) {
      // r̃² = ρ(r²) = c² log(1 + r²/c²): r̃ = sign(r)·c·√L, L = log(1 + r²/c²),
      // dr̃/dr = |r| / (c·√L·(1 + r²/c²)) (→ 1 as r → 0, where r̃ = r is used).
      const double q = r * r / (cauchy_ * cauchy_), L = std::log1p(q), rt = cauchy_ * std::sqrt(L);
      out = sw * (r > 0 ? rt : -rt);
      scale[p] *= std::abs(r) / (cauchy_ * std::sqrt(L) * (1 + q));
    }
    residuals[p] = out;
  }
  if (want_j)
    for (Eigen::Index j = 0; j < V; ++j) {
      if (!jacobians[j]) continue;
      for (std::size_t p = 0; p < n; ++p)
        for (int k = 0; k < 3; ++k)
          jacobians[j][3 * p + static_cast<std::size_t>(k)] = scale[p] * J(static_cast<Eigen::Index>(p), 3 * j + k);
    }
  return true;
}

}  // namespace sd

namespace sd {

BoundaryCost::BoundaryCost(SilhouetteScene& scene, int view, const std::vector<RimPoint>& rim, DistanceField mask_field,
                           double weight, double huber)
    : cam_(scene.views().at(static_cast<std::size_t>(view))),
      rest_cage_(scene.rest_cage().V),
      field_(std::move(mask_field)),
      s_(std::sqrt(weight)),
      huber_(huber) {
  if (rim.empty()) throw InvalidInput("boundary cost: no rim points in view '" + cam_.name + "'");
  if (field_.width != cam_.width || field_.height != cam_.height ||
      field_.values.size() !=
          static_cast<std::size_t>(field_.width + 2 * field_.pad) * (field_.height + 2 * field_.pad))
    throw InvalidInput("boundary cost: the distance field does not match camera '" + cam_.name + "'");
  const CageBinding& b = scene.binding();
  const Eigen::Index n = static_cast<Eigen::Index>(rim.size()), V = rest_cage_.rows();
  x_.resize(n, 3);
  c_.resize(n, V);
  for (Eigen::Index k = 0; k < n; ++k) {
    const std::uint32_t i = rim[static_cast<std::size_t>(k)].gaussian;
    if (i >= scene.rest().size()) throw InvalidInput("boundary cost: no Gaussian " + std::to_string(i));
    x_.row(k) = scene.rest().means.row(i).cast<double>();
    const float* ck = b.coefficients(i);
    for (Eigen::Index j = 0; j < V; ++j) c_(k, j) = ck[4 * j];
    offset_.push_back(rim[static_cast<std::size_t>(k)].offset);
  }
  grid_ = std::make_unique<ceres::Grid2D<double, 1>>(field_.values.data(), -field_.pad, field_.height + field_.pad,
                                                     -field_.pad, field_.width + field_.pad);
  interp_ = std::make_unique<ceres::BiCubicInterpolator<ceres::Grid2D<double, 1>>>(*grid_);
  set_num_residuals(static_cast<int>(n));
  for (Eigen::Index v = 0; v < V; ++v) mutable_parameter_block_sizes()->push_back(3);
}

bool BoundaryCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Index n = x_.rows(), V = rest_cage_.rows();
  Eigen::MatrixX3d delta(V, 3);
  for (Eigen::Index j = 0; j < V; ++j)
    for (int a = 0; a < 3; ++a) delta(j, a) = parameters[j][a] - rest_cage_(j, a);
  const Eigen::MatrixX3d mu = x_ + c_ * delta;
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Vector3d p = cam_.R * mu.row(k).transpose() + cam_.t;
    double r = 0;
    Eigen::Vector3d g = Eigen::Vector3d::Zero();  // ∂residual/∂μ_k
    if (p.z() > 1e-6) {
      const double u = cam_.fx * p.x() / p.z() + cam_.cx - 0.5, v = cam_.fy * p.y() / p.z() + cam_.cy - 0.5;
      double f = 0, dfdr = 0, dfdc = 0;
      interp_->Evaluate(v, u, &f, &dfdr, &dfdc);
      r = f - offset_[static_cast<std::size_t>(k)];
      double scale = s_;
      double out = s_ * r;
      if (huber_ > 0 && std::abs(r) > huber_) {
        const double rt = std::sqrt(2 * huber_ * std::abs(r) - huber_ * huber_);
        out = s_ * (r > 0 ? rt : -rt);
        scale *= huber_ / rt;
      }
      r = out;
      const Eigen::Vector3d dp(dfdc * cam_.fx / p.z(), dfdr * cam_.fy / p.z(),
                               -(dfdc * cam_.fx * p.x() + dfdr * cam_.fy * p.y()) / (p.z() * p.z()));
      g = scale * (cam_.R.transpose() * dp);
    }
    residuals[k] = r;
    if (!jacobians) continue;
    for (Eigen::Index j = 0; j < V; ++j) {
      if (!jacobians[j]) continue;
      for (int a = 0; a < 3; ++a) jacobians[j][3 * k + a] = c_(k, j) * g(a);
    }
  }
  return true;
}

}  // namespace sd

namespace sd {

InversionCost::InversionCost(SilhouetteScene& scene, const std::vector<std::uint32_t>& gaussians, double weight,
                             double tau)
    : rest_cage_(scene.rest_cage().V), s_(std::sqrt(weight)), tau_(tau) {
  if (gaussians.empty()) throw InvalidInput("inversion cost: no Gaussians");
  const CageBinding& b = scene.binding();
  const Eigen::Index V = rest_cage_.rows();
  for (std::uint32_t i : gaussians) {
    if (i >= scene.rest().size()) throw InvalidInput("inversion cost: no Gaussian " + std::to_string(i));
    const float* c = b.coefficients(i);
    Eigen::MatrixX3d g(V, 3);
    for (Eigen::Index j = 0; j < V; ++j) g.row(j) << c[4 * j + 1], c[4 * j + 2], c[4 * j + 3];
    grad_.push_back(std::move(g));
  }
  set_num_residuals(static_cast<int>(grad_.size()));
  for (Eigen::Index v = 0; v < V; ++v) mutable_parameter_block_sizes()->push_back(3);
}

bool InversionCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Index V = rest_cage_.rows();
  Eigen::MatrixX3d delta(V, 3);
  for (Eigen::Index j = 0; j < V; ++j)
    for (int a = 0; a < 3; ++a) delta(j, a) = parameters[j][a] - rest_cage_(j, a);
  for (std::size_t k = 0; k < grad_.size(); ++k) {
    const Eigen::Matrix3d J = Eigen::Matrix3d::Identity() + delta.transpose() * grad_[k];  // Σ_j δ_j ∇c_jᵀ
    const double det = J.determinant();
    const bool active = det < tau_;
    residuals[k] = active ? s_ * (tau_ - det) : 0.0;
    if (!jacobians) continue;
    // ∂det J/∂J = cof(J) (the cofactor matrix); ∂J/∂δ_{j,a} = e_a ∇c_jᵀ.
    Eigen::Matrix3d cof;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const int r1 = (r + 1) % 3, r2 = (r + 2) % 3, c1 = (c + 1) % 3, c2 = (c + 2) % 3;
        cof(r, c) = J(r1, c1) * J(r2, c2) - J(r1, c2) * J(r2, c1);
      }
    for (Eigen::Index j = 0; j < V; ++j) {
      if (!jacobians[j]) continue;
      const Eigen::Vector3d d =
          active ? Eigen::Vector3d(-s_ * (cof * grad_[k].row(j).transpose())) : Eigen::Vector3d::Zero();
      for (int a = 0; a < 3; ++a) jacobians[j][3 * k + static_cast<std::size_t>(a)] = d(a);
    }
  }
  return true;
}

}  // namespace sd
