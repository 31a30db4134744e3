#pragma once
/// \file A closed surface around a 3DGS scene, for the cage builder: the boundary of the union of
/// the Gaussians' kσ ellipsoids {x : (x−μ)ᵀ Σ⁻¹ (x−μ) ≤ k²} over the Gaussians whose opacity
/// reaches a threshold, grown by an offset ε (real scenes are sparse: without it the union is
/// thousands of separate blobs), meshed by marching tetrahedra; nested components (voids and what
/// floats in them) are removed, and so are components holding only a small fraction of the
/// centres (floaters), whose Gaussians are then reported as left outside.
///
/// Conservative where the grid cannot resolve a Gaussian: semi-axes are widened to at least one
/// grid step, and every selected centre gets a ball of radius √3·step, so the grid cell holding a
/// centre lies wholly inside the proxy — every selected centre is strictly inside the result,
/// whatever the resolution.
#include <sd/core/mesh/mesh.h>
#include <sd/splat/gaussians.h>

#include <cstddef>

namespace sd {

/// Which Gaussians make the proxy, how large their ellipsoids are, the grid and the growth ε.
struct SplatProxyOptions {
  double k = 2.0;               ///< ellipsoid radius in standard deviations
  double min_opacity = 0.05;    ///< Gaussians below this opacity are ignored
  int resolution = 64;          ///< grid steps along the longest side of the selected centres' box
  /// Gaussians whose longest kσ semi-axis exceeds this fraction of the box diagonal are ignored
  /// (background and floaters that would swallow the scene).
  double max_extent = 0.25;
  double offset = 0.02;         ///< ε, relative to the selected centres' bounding-box diagonal
  /// Components holding fewer than this fraction of the selected centres are dropped (0: keep all).
  double min_component_fraction = 0.01;
  bool core = false;            ///< also mesh the ungrown union (SplatProxy::core)
};

/// What the proxy construction selected, dropped and built.
struct SplatProxyStats {
  std::size_t gaussians = 0, selected = 0, below_opacity = 0, too_large = 0;
  std::size_t grid_points = 0, components_kept = 0, components_nested = 0, components_small = 0;
  std::size_t centres_dropped = 0;  ///< selected centres in the small components dropped
  std::size_t surface_vertices = 0, surface_faces = 0;  ///< of SplatProxy::surface
  double step = 0, offset = 0;      ///< absolute grid step and ε
};

/// The proxy surface, the ungrown union, and the centres the cage must enclose.
struct SplatProxy {
  Mesh surface;               ///< closed, manifold, outward (possibly several components)
  /// The union of the kσ ellipsoids itself (ε = 0, same grid, every component): what a cage
  /// around `surface` must not cut. Empty unless SplatProxyOptions::core.
  Mesh core;
  Eigen::MatrixX3d centres;   ///< the selected centres inside `surface` (N×3)
  SplatProxyStats stats;
};

/// Builds the proxy. Throws InvalidInput when no Gaussian is selected or the grid would be too large.
SplatProxy splat_proxy(const Gaussians& g, const SplatProxyOptions& options = {});

}  // namespace sd
