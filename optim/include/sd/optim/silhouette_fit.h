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
#include <cstddef>
#include <mutex>
#include <utility>
#include <vector>

namespace sd {

class SilhouetteScene {
 public:
  /// Binds `rest` to `rest_cage` (mean value coordinates; Gaussians outside the cage stay). Keeps
  /// the scene's degree-0 SH only (colour plays no part in a silhouette).
  SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views,
                  const RasterOptions& options = {});

  /// The same with coordinates computed elsewhere (CageDeformer::adopt): e.g. a nested edit's
  /// binding over its inner cage (NestedCageMap::bind), `rest_cage` that inner cage.
  SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, CageBinding binding, std::vector<Camera> views,
                  const RasterOptions& options = {});

  const Mesh& rest_cage() const { return cage_; }
  const std::vector<Camera>& views() const { return views_; }
  const RasterOptions& options() const { return options_; }
  const Gaussians& rest() const { return rest_; }
  /// The rest scene's mean value coordinates (held whole).
  const CageBinding& binding() const { return *deformer_.binding(); }
  /// New views (e.g. the next level of a coarse-to-fine fit), the binding kept.
  void set_views(std::vector<Camera> views);
  /// Blends of weight below this are left out of evaluate()'s Jacobians (see
  /// SilhouetteRasterizer::pixel_jacobians; default 0: exact).
  void set_jacobian_cutoff(double w) { cutoff_ = w; }

  /// α of view `view` at `pixels` for the cage with vertices `V` (#V×3) and, when J is not null,
  /// the Jacobian of those α with respect to the vertices (rows: pixels; column 3j + axis).
  /// Thread-safe (calls are serialized; each uses every thread). Each view's pixel rows are kept
  /// (memory: ~50 bytes per (pixel, Gaussian) entry): a call at the same vertices and pixels — a
  /// trial point's residuals, then its Jacobian — records them once.
  void evaluate(const Eigen::MatrixX3d& V, int view, const std::vector<std::uint32_t>& pixels,
                std::vector<float>& alpha, Eigen::MatrixXd* J);
  /// The whole alpha image of a view for cage vertices V.
  std::vector<float> alpha_image(const Eigen::MatrixX3d& V, int view);
  /// The smallest and largest det J (the deformation gradient of the cage map at the rest
  /// centres) over the Gaussians the cage moves, for cage vertices V: a fold shows as det J ≤ 0.
  std::pair<double, double> det_range(const Eigen::MatrixX3d& V) const;
  /// det J of every Gaussian for cage vertices V (NaN for those the cage does not move).
  std::vector<double> determinants(const Eigen::MatrixX3d& V) const;
  /// The rest scene deformed to cage vertices V (SH of degree 0 only: colour beyond it is dropped).
  Gaussians deformed(const Eigen::MatrixX3d& V);

 private:
  // What both constructors share: everything but the binding.
  SilhouetteScene(const Gaussians& rest, const Mesh& rest_cage, std::vector<Camera> views, const RasterOptions& options,
                  std::nullptr_t);
  static Gaussians silhouette_only(const Gaussians& g);
  void deform_to(const Eigen::MatrixX3d& V);  // (with the lock held)
  Gaussians rest_, current_;
  Mesh cage_, target_;
  std::vector<Camera> views_;
  RasterOptions options_;
  CageDeformer deformer_;
  SilhouetteRasterizer raster_;
  bool have_current_ = false;
  std::vector<Eigen::Matrix3d> js_;  // J Σ per Gaussian for target_ (the views' Jacobians share it)
  double cutoff_ = 0;
  struct Rows {  // one view's latest pixel rows: at vertices V, with that cut-off
    Eigen::MatrixX3d V;
    double cutoff = 0;
    PixelJacobians pj;
    bool valid = false;
  };
  std::vector<Rows> rows_;
  std::mutex lock_;
};

}  // namespace sd
