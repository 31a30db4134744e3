#pragma once
/// \file What the silhouette costs of a cage fit share (free of Ceres): the rest scene bound to
/// its rest cage once, the views, and the scene deformed to the latest target (so the costs of
/// several views evaluated at one set of cage vertices deform it once).
#include <sd/core/mesh/mesh.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/silhouette.h>

#include <Eigen/Core>
#include <mutex>
#include <vector>

namespace sd::optim {

class SilhouetteScene {
 public:
  /// Binds `rest` to `rest_cage` (mean value coordinates; Gaussians outside the cage stay).
  SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views,
                  const RasterOptions& options = {});

  const Mesh& rest_cage() const { return cage_; }
  const std::vector<Camera>& views() const { return views_; }
  const RasterOptions& options() const { return options_; }

  /// α of view `view` at `pixels` for the cage with vertices `V` (#V×3) and, when J is not null,
  /// the Jacobian of those α with respect to the vertices (rows: pixels; column 3j + axis).
  /// Thread-safe (calls are serialized; each uses every thread).
  void evaluate(const Eigen::MatrixX3d& V, int view, const std::vector<std::uint32_t>& pixels,
                std::vector<float>& alpha, Eigen::MatrixXd* J);
  /// The whole alpha image of a view for cage vertices V.
  std::vector<float> alpha_image(const Eigen::MatrixX3d& V, int view);
  /// The rest scene deformed to cage vertices V.
  Gaussians deformed(const Eigen::MatrixX3d& V);

 private:
  void deform_to(const Eigen::MatrixX3d& V);  // (with the lock held)
  Gaussians rest_, current_;
  Mesh cage_, target_;
  std::vector<Camera> views_;
  RasterOptions options_;
  CageDeformer deformer_;
  SilhouetteRasterizer raster_;
  bool have_current_ = false;
  std::mutex lock_;
};

}  // namespace sd::optim
