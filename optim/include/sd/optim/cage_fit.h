#pragma once
/// \file Fitting a cage to silhouettes (the library side of `cagefit`): the scene bound to its
/// rest cage, the masks resampled to each level's resolution, Levenberg–Marquardt (Ceres, dense
/// normal Cholesky: a cage has a few hundred coordinates, and every pixel depends on all of them
/// through mean value coordinates, so the Jacobian is dense) on the soft-silhouette and boundary
/// residuals of every view plus an ARAP term, with chosen vertices held. Free of Ceres.
#include <sd/core/image/image.h>
#include <sd/core/mesh/mesh.h>
#include <sd/optim/arap.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <functional>
#include <string>
#include <vector>

namespace sd {
class CageBinding;
}

namespace sd {

/// Where a fit is, for progress lines: level (0-based) of the levels used, round of the rounds per
/// level, Levenberg–Marquardt iteration of the round, and the cost at the accepted point.
struct CageFitProgress {
  int level = 0, levels = 1, resolution = 0, round = 0, rounds = 1, iteration = 0;
  double cost = 0;
};

struct CageFitOptions {
  int resolution = 128;  ///< pixels along the longer side of every view at the finest level
  /// Coarse to fine: level l of L fits at resolution / 2^(L−1−l), skipped where that is under 16
  /// pixels or any view's mask would span fewer than 24 (too small to have an outline to follow).
  int levels = 2;
  int iterations = 30;  ///< Levenberg–Marquardt iterations at most, per level
  /// Rounds per level: each picks the pixels and rim points again from the render at its start
  /// and runs its share of the level's iterations.
  int rounds = 4;
  /// Weight of the ARAP term. The data terms are normalised to a 64-pixel view (a pixel residual
  /// weighs (64/r)², a boundary residual is in 64-pixel units and weighs 64/r at resolution r), so
  /// the weights mean the same at every level.
  double arap = 10;
  EdgeWeights weights = EdgeWeights::Uniform;
  double laplacian = 0;  ///< weight of the uniform Laplacian of the displacement (LaplacianCost; 0: off)
  /// Weight of the inversion penalty (InversionCost, det J < 0.2 at 2000 Gaussians per round:
  /// 1000 strided, the 1000 of smallest det J; 0: off).
  double inversion = 10.0;
  /// With a single view (a sketch): weight of each vertex's displacement along the view's axis,
  /// in units of 1/64 of the cage's bounding-box diagonal (depth the outline cannot show).
  double sketch_depth = 1.0;
  double huber = 0;   ///< per-pixel Huber threshold on α − M (0: plain squares)
  double cauchy = 0;  ///< per-pixel Cauchy scale on α − M instead (0: off; not with huber)
  /// Edge weighting: each pixel's squared residual weighs 1 + edge_weight·exp(−d²/2), d its
  /// distance in pixels (at the level's resolution) to the mask's outline — the outline's pixels
  /// count more than the interior's (0: off).
  double edge_weight = 0;
  double sharpness = 0;  ///< α sharpened about ½ before the comparison (SilhouetteCost; 0: off)
  /// Weight of the boundary term (rim points pulled onto the masks' outlines; 0: off) and its
  /// Huber threshold in 64-pixel units.
  double boundary = 1.0, boundary_huber = 2.0;
  /// The linear solver of each Levenberg–Marquardt step: dense normal Cholesky (exact steps; JᵀJ
  /// costs rows × (3V)²) or conjugate gradients on the normal equations (CGNR, Jacobi
  /// preconditioner: inexact steps, J and Jᵀ products only, rows × 3V each). Auto: CGNR for more
  /// than 500 cage vertices or 5000 residual rows (several full views: on the creature's 8 views
  /// it was both faster and more accurate than dense), dense below (a sketch, where exact steps
  /// converged further).
  enum class Solver { Auto, Dense, ConjugateGradients } solver = Solver::Auto;
  /// The Levenberg–Marquardt steps' Jacobian leaves out blends of weight T_p·a_i/(1 − a_i) below
  /// this (SilhouetteRasterizer::pixel_jacobians; 0: every blend). The residuals stay exact. At
  /// 128² about 9 in 10 of the band's blends lie behind pixels at least 99 % opaque, so the fit gets
  /// faster, but less accurate: on the creature 1e-3 took 39 s instead of 75 s and reached IoU 0.962
  /// instead of 0.986 on unseen views, 1e-4 42 s and 0.973. Hence the exact default.
  double jacobian_cutoff = 0;
  /// Where the fit starts (#V×3; empty: the rest cage). The regularisers still measure against
  /// the rest cage: e.g. an edit's target refined from its rough pose.
  Eigen::MatrixX3d start;
  /// The silhouettes to match when the scene's Gaussians only stand in for them — e.g. a radiance
  /// field's own renders through an edit, its density as the Gaussians (cagefit --edit on a
  /// field). Given cage vertices and the views of a level, α of each view (or nothing, when those
  /// vertices cannot be rendered: the stand-in's own α is then used). Each round then fits
  /// α(V) + (α_actual(V_k) − α(V_k)) to the masks, V_k the vertices at the round's start (in the
  /// sharpened space of `sharpness`): the Gaussians give the Jacobian and the change, the actual
  /// render the level, so the rounds settle where the actual silhouette matches (a defect
  /// correction). Pixels are picked where the actual render and the mask disagree; IoU before and
  /// after are the actual renders'.
  std::function<std::vector<std::vector<float>>(const Eigen::MatrixX3d& V, const std::vector<Camera>& views)> actual;
  /// Whether cage vertices are acceptable (may be empty: all are) — e.g. an edit's inner cage
  /// strictly inside its outer cage and not crossing itself. A round that ends outside is cut back
  /// along its way from the round's start to the furthest acceptable point found by bisection, and
  /// the next round starts there; the start must be acceptable.
  std::function<bool(const Eigen::MatrixX3d& V)> valid;
  std::vector<bool> fixed;  ///< per cage vertex: held where it is (empty: none)
  RasterOptions raster;     ///< background unused; antialiasing as the scene's
  /// Called after each iteration (may be empty).
  std::function<void(const struct CageFitProgress&)> progress;
};

/// One round of one level of a coarse-to-fine fit.
struct CageFitLevel {
  int resolution = 0;
  /// Pixels in the problem, all views: where the render and the mask disagree or near either outline.
  std::size_t residual_pixels = 0;
  std::size_t rim_points = 0;  ///< boundary residuals, all views
  int iterations = 0;
  std::vector<double> cost;  ///< at the start and after each iteration (the accepted point)
  std::string termination;   ///< Ceres' termination type and message
  /// With CageFitOptions::valid: the fraction of the round's step kept (1: all of it).
  double kept = 1;
  double seconds = 0;
};

struct CageFitResult {
  Mesh fitted;                                ///< the rest cage's faces, fitted vertices
  std::vector<double> iou_before, iou_after;  ///< per view, α ≥ ½ against the mask ≥ ½, at the finest resolution
  /// With CageFitOptions::actual: the same of the Gaussians standing in (iou_* are the actual's).
  std::vector<double> stand_in_iou_before, stand_in_iou_after;
  std::vector<CageFitLevel> levels;  ///< one entry per round of each level
  int iterations = 0;                ///< all levels
  std::string termination;           ///< the last level's
  double arap_energy = 0;            ///< of the fitted cage against the rest (uniform weights)
  double det_min = 1, det_max = 1;   ///< det J over the Gaussians the cage moves, fitted cage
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

/// The same with the scene bound elsewhere: `binding` (over `cage`'s vertices, covering `rest`)
/// gives each Gaussian's coordinates — e.g. NestedCageMap::bind, to fit the inner cage of a
/// nested edit (`cage` the rest inner cage; the fitted cage is the edit's target).
CageFitResult fit_cage_to_masks(const Gaussians& rest, const Mesh& cage, CageBinding binding,
                                const std::vector<Camera>& cameras, const std::vector<Image>& masks,
                                const CageFitOptions& options = {});

}  // namespace sd
