#include <sd/core/error.h>
#include <sd/optim/costs.h>
#include <sd/optim/silhouette_fit.h>

#include <cmath>
#include <string>

namespace sd::optim {

SilhouetteCost::SilhouetteCost(SilhouetteScene& scene, int view, std::vector<std::uint32_t> pixels,
                               std::vector<float> mask, double weight, double huber, double sharpness)
    : scene_(scene),
      view_(view),
      pixels_(std::move(pixels)),
      mask_(std::move(mask)),
      s_(std::sqrt(weight)),
      huber_(huber),
      sharpness_(sharpness) {
  if (pixels_.size() != mask_.size())
    throw InvalidInput("silhouette cost: " + std::to_string(mask_.size()) + " mask values for " +
                       std::to_string(pixels_.size()) + " pixels");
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
  std::vector<double> scale(n, s_);
  for (std::size_t p = 0; p < n; ++p) {
    double a = alpha[p];
    if (sharpness_ > 0) {
      // σ(k(α − ½)) rescaled to map 0 → 0 and 1 → 1: the outline at α = ½ kept, the soft tails of
      // the splats' edges (which binary masks do not have) made steep on both sides alike.
      const double lo = 1 / (1 + std::exp(sharpness_ / 2)), hi = 1 / (1 + std::exp(-sharpness_ / 2));
      const double sg = 1 / (1 + std::exp(-sharpness_ * (a - 0.5)));
      a = (sg - lo) / (hi - lo);
      scale[p] *= sharpness_ * sg * (1 - sg) / (hi - lo);
    }
    const double r = a - double(mask_[p]);
    double out = s_ * r;
    if (huber_ > 0 && std::abs(r) > huber_) {
      // Beyond δ: r̃² = ρ(r²) = 2δ|r| − δ², r̃ = sign(r)·√(2δ|r| − δ²), dr̃/dr = δ/|r̃|.
      const double rt = std::sqrt(2 * huber_ * std::abs(r) - huber_ * huber_);
      out = s_ * (r > 0 ? rt : -rt);
      scale[p] *= huber_ / rt;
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

}  // namespace sd::optim
