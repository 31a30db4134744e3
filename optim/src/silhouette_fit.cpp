#include <sd/core/error.h>
#include <sd/optim/silhouette_fit.h>

#include <string>

namespace sd::optim {

SilhouetteScene::SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views,
                                 const RasterOptions& options)
    : rest_(rest),
      cage_(rest_cage),
      target_(rest_cage),
      views_(std::move(views)),
      options_(options),
      deformer_(rest_cage) {
  if (views_.empty()) throw InvalidInput("silhouette fit: no views");
  deformer_.bind(rest_);
}

void SilhouetteScene::deform_to(const Eigen::MatrixX3d& V) {
  if (V.rows() != cage_.V.rows())
    throw InvalidInput("silhouette fit: " + std::to_string(V.rows()) + " vertices for a cage of " +
                       std::to_string(cage_.V.rows()));
  if (have_current_ && V == target_.V) return;
  target_.V = V;
  current_ = rest_;
  deformer_.deform(target_, current_);
  have_current_ = true;
}

void SilhouetteScene::evaluate(const Eigen::MatrixX3d& V, int view, const std::vector<std::uint32_t>& pixels,
                               std::vector<float>& alpha, Eigen::MatrixXd* J) {
  const std::lock_guard<std::mutex> guard(lock_);
  if (view < 0 || view >= static_cast<int>(views_.size()))
    throw InvalidInput("silhouette fit: no view " + std::to_string(view));
  deform_to(V);
  const Camera& cam = views_[static_cast<std::size_t>(view)];
  if (!J) {  // residuals only (Ceres' trial steps): the alpha pass, without recording blends
    std::vector<float> image;
    raster_.alpha(current_, cam, options_, image);
    alpha.resize(pixels.size());
    for (std::size_t k = 0; k < pixels.size(); ++k) {
      if (pixels[k] >= image.size()) throw InvalidInput("silhouette fit: pixel " + std::to_string(pixels[k]) + " outside the view");
      alpha[k] = image[pixels[k]];
    }
    return;
  }
  PixelJacobians pj;
  raster_.pixel_jacobians(current_, cam, options_, pixels, pj);
  alpha = pj.alpha;
  *J = deformer_.vertex_jacobian(rest_, target_, current_, cam, options_, pj);
}

std::vector<float> SilhouetteScene::alpha_image(const Eigen::MatrixX3d& V, int view) {
  const std::lock_guard<std::mutex> guard(lock_);
  deform_to(V);
  std::vector<float> a;
  raster_.alpha(current_, views_.at(static_cast<std::size_t>(view)), options_, a);
  return a;
}

Gaussians SilhouetteScene::deformed(const Eigen::MatrixX3d& V) {
  const std::lock_guard<std::mutex> guard(lock_);
  deform_to(V);
  return current_;
}

}  // namespace sd::optim
