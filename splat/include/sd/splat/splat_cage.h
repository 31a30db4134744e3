#pragma once
/// \file A cage for a 3DGS scene in one call (what `splatdeform --auto-cage N`, `cagebuild
/// scene.ply` and the demo use): the scene's proxy surface (splat_proxy.h: the grown union of kσ
/// ellipsoids, floaters dropped), then build_cage (sd/core/cage/build.h) on it — the seed method's
/// enveloping collapse with push-out, tightened against the *ungrown* union (the surface the cage
/// must not cut), with the selected Gaussian centres as points the cage must enclose.
#include <sd/core/cage/build.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/splat_proxy.h>

namespace sd {

/// Options of build_splat_cage.
struct SplatCageOptions {
  /// The cage pipeline: `cage.simplify.target_vertices` is the vertex count (default 300),
  /// progress, verification and distances as build_cage has them. ProxyMode::Auto means no
  /// further proxy (the ellipsoid union is already a clean closed surface); `guard`, `enclose`
  /// and `keep_proxy` are set here.
  BuildCageOptions cage;
  SplatProxyOptions proxy;  ///< `core` is always on (the cage is tightened against it)
  bool keep_proxy = false;  ///< return the splat proxy surface (SplatCage::splat_proxy_surface)
};

/// build_cage's result, plus the splat proxy's figures. `points_outside` counts the selected
/// Gaussian centres outside the cage (winding number < ½); `distances` are to the splat proxy.
struct SplatCage : BuiltCage {
  SplatProxyStats splat_proxy;
  double splat_proxy_seconds = 0;
  std::size_t centres_enclosed = 0;  ///< selected centres the cage must contain
  /// All Gaussians whose centre is outside the cage (the left-out floaters and fringe among
  /// them: `splatdeform --outside keep` leaves those as they are), and their share of the
  /// scene's total opacity mass (Σ sigmoid(logit) outside / Σ over all).
  std::size_t gaussians_outside = 0;
  double opacity_outside = 0;
  Mesh splat_proxy_surface;  ///< with keep_proxy
};

/// Builds the cage. Throws InvalidInput when no Gaussian is selected, the proxy grid would be too
/// large, or the proxy has fewer vertices than requested (naming options.cage.name).
SplatCage build_splat_cage(const Gaussians& g, const SplatCageOptions& options = {});

}  // namespace sd
