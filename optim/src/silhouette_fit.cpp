#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/optim/silhouette_fit.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <string>

namespace sd {

// Colour plays no part in a silhouette: SH beyond the constant band (and unknown properties)
// are dropped, so each deform skips their rotation.
Gaussians SilhouetteScene::silhouette_only(const Gaussians& g) {
  Gaussians out = g;
  if (out.sh_degree > 0) {
    out.sh = out.sh.leftCols(3).eval();
    out.sh_degree = 0;
  }
  out.extras.clear();
  return out;
}

SilhouetteScene::SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views,
                                 const RasterOptions& options, std::nullptr_t)
    : rest_(silhouette_only(rest)),
      cage_(rest_cage),
      target_(rest_cage),
      views_(std::move(views)),
      options_(options),
      deformer_(rest_cage) {
  if (views_.empty()) throw InvalidInput("silhouette fit: no views");
}

SilhouetteScene::SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views,
                                 const RasterOptions& options)
    : SilhouetteScene(rest, rest_cage, std::move(views), options, nullptr) {
  deformer_.bind(rest_);
  if (!deformer_.binding()) throw InvalidInput("silhouette fit: the scene's binding does not fit in memory");
}

SilhouetteScene::SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, CageBinding binding,
                                 std::vector<Camera> views, const RasterOptions& options)
    : SilhouetteScene(rest, rest_cage, std::move(views), options, nullptr) {
  deformer_.adopt(rest_, std::move(binding));
}

void SilhouetteScene::set_views(std::vector<Camera> views) {
  const std::lock_guard<std::mutex> guard(lock_);
  if (views.empty()) throw InvalidInput("silhouette fit: no views");
  views_ = std::move(views);
  rows_.clear();
}

void SilhouetteScene::deform_to(const Eigen::MatrixX3d& V) {
  if (V.rows() != cage_.V.rows())
    throw InvalidInput("silhouette fit: " + std::to_string(V.rows()) + " vertices for a cage of " +
                       std::to_string(cage_.V.rows()));
  if (have_current_ && V == target_.V) return;
  target_.V = V;
  current_ = rest_;
  deformer_.deform(target_, current_, js_);  // (J Σ for the views' Jacobians, in the same pass)
  have_current_ = true;
}

void SilhouetteScene::evaluate(const Eigen::MatrixX3d& V, int view, const std::vector<std::uint32_t>& pixels,
                               std::vector<float>& alpha, Eigen::MatrixXd* J) {
  const std::lock_guard<std::mutex> guard(lock_);
  if (view < 0 || view >= static_cast<int>(views_.size()))
    throw InvalidInput("silhouette fit: no view " + std::to_string(view));
  deform_to(V);
  const Camera& cam = views_[static_cast<std::size_t>(view)];
  // The pixels' rows (their blends), recorded for every evaluation, Ceres' trial steps (residuals
  // only) included, and kept per view: a step that is accepted, most are, asks next for the
  // Jacobian at the same vertices, and then only the chain through the cage is left to do.
  // (A trial that only rasterized α cost a whole alpha pass more per view and accepted step.)
  if (rows_.size() != views_.size()) rows_.assign(views_.size(), Rows{});
  Rows& kept = rows_[static_cast<std::size_t>(view)];
  if (!(kept.valid && kept.V == V && kept.cutoff == cutoff_ && kept.pj.pixels == pixels)) {
    kept.valid = false;
    raster_.pixel_jacobians(current_, cam, options_, pixels, kept.pj, cutoff_);
    kept.V = V, kept.cutoff = cutoff_, kept.valid = true;
  }
  const PixelJacobians& pj = kept.pj;
  alpha = pj.alpha;
  if (!J) return;
  *J = deformer_.vertex_jacobian(rest_, target_, current_, cam, options_, pj, js_);
}

std::vector<float> SilhouetteScene::alpha_image(const Eigen::MatrixX3d& V, int view) {
  const std::lock_guard<std::mutex> guard(lock_);
  deform_to(V);
  std::vector<float> a;
  raster_.alpha(current_, views_.at(static_cast<std::size_t>(view)), options_, a);
  return a;
}

std::vector<double> SilhouetteScene::determinants(const Eigen::MatrixX3d& V) const {
  if (V.rows() != cage_.V.rows())
    throw InvalidInput("silhouette fit: " + std::to_string(V.rows()) + " vertices for a cage of " +
                       std::to_string(cage_.V.rows()));
  const Eigen::MatrixX3d delta = V - cage_.V;
  const CageBinding& b = binding();
  std::vector<double> out(static_cast<std::size_t>(rest_.size()), std::numeric_limits<double>::quiet_NaN());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, rest_.size(), 4096),
                    [&](const tbb::blocked_range<Eigen::Index>& range) {
                      for (Eigen::Index i = range.begin(); i < range.end(); ++i) {
                        if (b.inside(i) < 0.5f) continue;
                        const float* c = b.coefficients(i);
                        Eigen::Matrix3d J = Eigen::Matrix3d::Identity();
                        for (Eigen::Index j = 0; j < delta.rows(); ++j)
                          J += delta.row(j).transpose() * Eigen::RowVector3d(c[4 * j + 1], c[4 * j + 2], c[4 * j + 3]);
                        out[static_cast<std::size_t>(i)] = J.determinant();
                      }
                    });
  return out;
}

std::pair<double, double> SilhouetteScene::det_range(const Eigen::MatrixX3d& V) const {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double d : determinants(V))
    if (!std::isnan(d)) lo = std::min(lo, d), hi = std::max(hi, d);
  return lo <= hi ? std::pair{lo, hi} : std::pair{1.0, 1.0};
}

Gaussians SilhouetteScene::deformed(const Eigen::MatrixX3d& V) {
  const std::lock_guard<std::mutex> guard(lock_);
  deform_to(V);
  return current_;
}

}  // namespace sd
