#pragma once
/// \file The differentiable silhouette of a splat scene: the rasterizer's alpha (1 − T) and its
/// backward pass, for fitting cages to masks (optim/, `cagefit`).
///
/// The forward pass is render()'s, phase for phase ([3dgs-raster]: the same projection, tiles,
/// depth order and cut-offs — α < 1/255 skipped, a pixel stops at T < 1e-4), so the alpha it
/// returns is render()'s to the bit. The backward pass differentiates that forward exactly where
/// it is differentiable: with the set of Gaussians blended into each pixel held fixed,
///   α_p = 1 − Π_i (1 − a_i),  ∂α_p/∂a_i = T_p / (1 − a_i),
///   a_i = min(0.99, o_i·exp(power_i)),  power_i = −½ dᵀ conic_i d,  d = mean2D_i − pixel,
/// then through the EWA projection (mean2D, conic = (J W Σ Wᵀ Jᵀ + 0.3 I)⁻¹ with the reference's
/// 1.3·tan(fov/2) clamp in J, and the antialiased opacity factor) to each Gaussian's world mean
/// μ and 3D covariance Σ. The events where that set changes (a Gaussian crossing 1/255, a pixel's
/// T crossing 1e-4, a Gaussian leaving a tile or the near plane, a clamp of α at 0.99) are where
/// it is not differentiable; there the one-sided derivative of the current set is returned.
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace sd {
namespace detail {
struct View;
}

/// Gradients of a loss with respect to each Gaussian's world mean and covariance.
struct SilhouetteGradients {
  Eigen::MatrixX3d mean;  ///< ∂L/∂μ_i, N×3
  /// ∂L/∂Σ_i, N×6, for the six entries (xx, xy, xz, yy, yz, zz) of the symmetric Σ_i, an
  /// off-diagonal entry moving both of its places: dL = Σ_k cov(i, k)·dΣ_i,k.
  Eigen::Matrix<double, Eigen::Dynamic, 6> cov;
};

/// The per-Gaussian Jacobian of the projection: rows (mean2D x, mean2D y, conic a, b, c,
/// opacity after the antialiasing factor), columns (μ x, y, z, Σ xx, xy, xz, yy, yz, zz) with the
/// covariance convention of SilhouetteGradients. Zero for a Gaussian the camera culls.
using ProjectionJacobian = Eigen::Matrix<double, 6, 9>;
ProjectionJacobian projection_jacobian(const Gaussians& g, Eigen::Index i, const Camera& cam,
                                       const RasterOptions& options);

/// Rows of the Jacobian of a render's alpha at chosen pixels (what least squares on masks needs):
/// for request k, the Gaussians blended into that pixel whose α moves (not clamped at 0.99),
/// each with ∂α_p/∂(mean2D x, y, conic a, b, c, opacity) — chain them through
/// projection_jacobian to the means and covariances.
struct PixelJacobians {
  std::vector<std::uint32_t> pixels;  ///< the requested pixels (row-major index), as given
  std::vector<std::size_t> start;     ///< request k's entries are [start[k], start[k + 1])
  std::vector<std::uint32_t> gaussian;
  std::vector<std::array<double, 6>> d;
  std::vector<float> alpha;  ///< α at each requested pixel
};

/// A rasterizer that also runs the silhouette's backward pass; it keeps its scratch buffers
/// between calls (not thread-safe; use one per thread).
class SilhouetteRasterizer {
 public:
  SilhouetteRasterizer();
  ~SilhouetteRasterizer();
  SilhouetteRasterizer(const SilhouetteRasterizer&) = delete;
  SilhouetteRasterizer& operator=(const SilhouetteRasterizer&) = delete;

  /// The alpha of the render (W·H, row-major, top row first): render()'s alpha, to the bit.
  void alpha(const Gaussians& g, const Camera& cam, const RasterOptions& options, std::vector<float>& alpha);

  /// The gradient of L = Σ_p dL_dalpha[p]·α_p (dL_dalpha: W·H values) with respect to every
  /// Gaussian's mean and covariance; `alpha`, when given, receives the forward alpha.
  /// Memory: 6 doubles and a slot index per (Gaussian, tile) pair of the render and 6 doubles per
  /// Gaussian, besides the forward's buffers.
  void backward(const Gaussians& g, const Camera& cam, const RasterOptions& options,
                const std::vector<float>& dL_dalpha, SilhouetteGradients& out, std::vector<float>* alpha = nullptr);

  /// The Jacobian rows of α at `pixels` (row-major indices, each < W·H; InvalidInput otherwise).
  /// With `min_weight` > 0, a blend whose weight ∂α_p/∂a_i · a_i = T_p·a_i/(1 − a_i) is below it
  /// is left out of its row (T_p the pixel's final transmittance, a_i the blend's α): a solver's
  /// approximate Jacobian. Behind a nearly opaque pixel (T_p ≤ 1 %) most blends are so, and
  /// they are most of a silhouette band's blends.
  void pixel_jacobians(const Gaussians& g, const Camera& cam, const RasterOptions& options,
                       const std::vector<std::uint32_t>& pixels, PixelJacobians& out, double min_weight = 0);

  struct Scratch;

 private:
  void backward_impl(const Gaussians& g, const Camera& cam, const detail::View& v, const RasterOptions& options,
                     const std::vector<float>& dL_dalpha, SilhouetteGradients& out, std::vector<float>* alpha);
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace sd
