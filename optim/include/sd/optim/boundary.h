#pragma once
/// \file The boundary term of the cage fit (free of Ceres): signed distance transforms of binary
/// silhouettes and the scene's rim points, whose projections the fit pulls onto a mask's outline
/// (BoundaryCost in costs.h). Far from the outline a pixel residual α − M has no gradient; the
/// distance to the outline does, so this term gives the fit a wide basin of attraction before
/// the per-pixel term refines.
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <cstdint>
#include <vector>

namespace sd {
class CageBinding;
}

namespace sd {

/// A signed distance field on a padded pixel grid: value(x, y) for x in [-pad, width + pad),
/// y in [-pad, height + pad), row-major from (-pad, -pad). Pixel centres at integer coordinates,
/// as Camera::project and the rasterizer place them.
struct DistanceField {
  int width = 0, height = 0, pad = 0;
  std::vector<double> values;  ///< (height + 2 pad) × (width + 2 pad)
  double at(int x, int y) const {
    return values[static_cast<std::size_t>(y + pad) * static_cast<std::size_t>(width + 2 * pad) +
                  static_cast<std::size_t>(x + pad)];
  }
};

/// The exact Euclidean signed distance (in pixels) to the outline of {inside ≥ ½} (width ×
/// height values, row-major; outside the image counts as outside): negative inside, positive
/// outside, ±½ at the pixels on either side of the outline (the outline runs between pixel
/// centres). `pad` extra pixels on every side keep a gradient for points that leave the image.
DistanceField signed_distance(const std::vector<float>& inside, int width, int height, int pad);

/// A Gaussian on the rendered rim of one view, and the signed distance (pixels) of its projected
/// centre from that render's outline: the fit asks the same distance of it from the mask's.
struct RimPoint {
  std::uint32_t gaussian = 0;
  double offset = 0;
};

/// The rim points of `scene` (the bound scene as deformed now) in view `cam`, given the signed
/// distance field of that view's render (cam.width × cam.height): for every pixel just inside
/// the outline, the nearest projected centre within `reach` pixels of a Gaussian the cage moves
/// (inside its rest cage, binding.inside ≥ ½), at least 0.2 opaque and in front of the camera;
/// each Gaussian once, in index order. The offset is the field at the projection, interpolated
/// as BoundaryCost interpolates (so the render itself scores zero).
std::vector<RimPoint> rim_points(const Gaussians& scene, const CageBinding& binding, const Camera& cam,
                                 const DistanceField& render_field, double reach = 4.0);

}  // namespace sd
