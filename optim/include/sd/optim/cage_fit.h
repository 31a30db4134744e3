#pragma once
/// \file Fitting a cage to silhouettes (the library side of `cagefit`): the scene bound to its
/// rest cage, the masks resampled to the fit resolution, Levenberg–Marquardt (Ceres, dense QR:
/// a cage has a few hundred coordinates, and every pixel depends on all of them through mean
/// value coordinates, so the Jacobian is dense) on the soft-silhouette residuals of every view
/// plus an ARAP term, with chosen vertices held. Free of Ceres.
#include <sd/core/image/image.h>
#include <sd/core/mesh/mesh.h>
#include <sd/optim/arap.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <functional>
#include <string>
#include <vector>

namespace sd::optim {

struct CageFitOptions {
  int resolution = 64;  ///< pixels along the longer side of every view during the fit
  int iterations = 30;  ///< Levenberg–Marquardt iterations at most
  double arap = 1e-2;   ///< weight of the ARAP term (against one view's pixel residuals)
  EdgeWeights weights = EdgeWeights::Uniform;
  double huber = 0;         ///< per-pixel Huber threshold on α − M (0: plain squares)
  double sharpness = 0;     ///< α sharpened about ½ before the comparison (SilhouetteCost; 0: off)
  std::vector<bool> fixed;  ///< per cage vertex: held where it is (empty: none)
  RasterOptions raster;     ///< background unused; antialiasing as the scene's
  /// Called after each iteration with (iteration, cost); may be empty.
  std::function<void(int, double)> progress;
};

struct CageFitResult {
  Mesh fitted;                                ///< the rest cage's faces, fitted vertices
  std::vector<double> iou_before, iou_after;  ///< per view, α ≥ ½ against the mask ≥ ½, at the fit resolution
  std::vector<double> cost;                   ///< Ceres' cost at the start and after each iteration
  int iterations = 0;
  std::size_t residual_pixels = 0;  ///< pixels in the problem, all views (near the rest scene's or a mask's outline)
  std::string termination;          ///< Ceres' termination type and message
  double arap_energy = 0;           ///< of the fitted cage against the rest (uniform weights)
  double seconds = 0;
};

/// The camera scaled so that its longer side has `resolution` pixels (focal lengths and
/// principal point with it).
Camera scaled_camera(const Camera& camera, int resolution);

/// A mask (channel 0; ≥ ½ inside) resampled by area to width × height: each value is the fraction
/// of that pixel covered by inside pixels.
std::vector<float> resample_mask(const Image& mask, int width, int height);

/// Intersection over union of α ≥ ½ and mask ≥ ½ (1 when both are empty).
double silhouette_iou(const std::vector<float>& alpha, const std::vector<float>& mask);

/// Fits the vertices of `cage` (around `rest`) so that the deformed scene's silhouettes match
/// `masks` (one per camera, any size). InvalidInput for mismatched counts, an empty or full mask,
/// a fixed list of the wrong size.
CageFitResult fit_cage_to_masks(const Gaussians& rest, const Mesh& cage, const std::vector<Camera>& cameras,
                                const std::vector<Image>& masks, const CageFitOptions& options = {});

}  // namespace sd::optim
