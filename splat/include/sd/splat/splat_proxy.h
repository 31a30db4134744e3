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
#include <vector>

namespace sd {

/// Which Gaussians make the proxy, how large their ellipsoids are, the grid and the growth ε.
struct SplatProxyOptions {
  double k = 2.0;             ///< ellipsoid radius in standard deviations
  double min_opacity = 0.05;  ///< Gaussians below this opacity are ignored
  int resolution = 64;        ///< grid steps along the longest side of the robust box
  /// The robust box: per axis, the opacity-weighted quantiles robust_fraction and
  /// 1 − robust_fraction of the centres above the opacity threshold (a few far floaters do not
  /// stretch it). Its diagonal is the scale of max_extent, offset and min_density.
  double robust_fraction = 0.01;
  /// Gaussians whose longest kσ semi-axis exceeds this fraction of the robust diagonal are ignored
  /// (background and floaters that would swallow the scene).
  double max_extent = 0.25;
  /// Fringe: Gaussians larger than fringe_size × the median longest kσ semi-axis and fainter than
  /// fringe_opacity are ignored (the soft haze around a capture's borders; 0: keep them).
  double fringe_size = 8.0;
  double fringe_opacity = 0.5;
  /// Sparse floaters: Gaussians whose neighbourhood (cells of 1/32 of the robust diagonal, 3×3×3
  /// around it) holds less than min_density × the median neighbourhood's opacity mass are ignored
  /// (0: keep them).
  double min_density = 0.05;
  double offset = 0.02;  ///< ε, relative to the robust diagonal
  /// Morphological closing of the grown union by a ball of this radius (relative to the robust
  /// diagonal): fills the gaps and tunnels between blades, leaves and limbs narrower than about
  /// twice it — handles a coarse cage cannot follow (each keeps the cage's genus up, and the
  /// collapse stalls around them). 0: none; negative: chosen by build_splat_cage from the cage's
  /// vertex count (splat_proxy alone treats it as 0).
  double closing = -1;
  /// Components holding fewer than this fraction of the selected centres are dropped (0: keep all).
  double min_component_fraction = 0.01;
  bool core = false;  ///< also mesh the ungrown union (SplatProxy::core)
  /// Mesh `surface` on the grid coarsened by this factor (coarsen_grid: each coarse point the
  /// minimum of the fine values around it), at the level that puts it about ε out along the axes
  /// (never below the ungrown union's own level): about coarsen² fewer vertices for the collapse,
  /// and still enclosing the fine union (`core`, which stays on the fine grid) exactly. 0: the
  /// smallest factor (1–8) whose surface fits max_vertices; 1: the fine grid itself.
  int coarsen = 0;
  /// The surface's vertex budget when coarsen is 0: the fine grid while its surface fits, else the
  /// smallest coarsening that does (or 8). 0: none (the fine grid); negative: chosen by
  /// build_splat_cage from the cage's vertex count (auto_splat_budget; splat_proxy alone treats
  /// it as 0).
  long max_vertices = -1;
};

/// The automatic vertex budget of a splat proxy's surface for a cage of `vertices` vertices:
/// max(15000, 40 × vertices). The mesh proxies' rule (auto_proxy_budget) with a higher floor:
/// the cage is tightened toward the fine union afterwards, which takes longer the coarser the
/// surface was, so a coarser one than this saves nothing.
long auto_splat_budget(int vertices);

/// What the proxy construction selected, dropped and built.
struct SplatProxyStats {
  std::size_t gaussians = 0, selected = 0, below_opacity = 0, too_large = 0;
  std::size_t fringe = 0, sparse = 0;  ///< left out as fringe / sparse floaters
  Eigen::Vector3d robust_lo = Eigen::Vector3d::Zero(), robust_hi = Eigen::Vector3d::Zero();  ///< the robust box
  std::size_t grid_points = 0, components_kept = 0, components_nested = 0, components_small = 0;
  std::size_t centres_dropped = 0;                      ///< selected centres in the small components dropped
  std::size_t surface_vertices = 0, surface_faces = 0;  ///< of SplatProxy::surface
  double step = 0, offset = 0;                          ///< absolute grid step and ε
  int coarsen = 1;                 ///< factor of the grid `surface` was meshed on (its step: coarsen × step)
  double surface_level = 0;        ///< the level `surface` was meshed at (ε on the fine grid)
  long vertex_budget = 0;          ///< the budget the factor was chosen for (0: none, or a fixed factor)
  double closing = 0;              ///< absolute closing radius (0: none)
  std::size_t closing_points = 0;  ///< grid points the closing added
};

/// The proxy surface, the ungrown union, and the centres the cage must enclose.
struct SplatProxy {
  Mesh surface;  ///< closed, manifold, outward (possibly several components)
  /// The union of the kσ ellipsoids itself (ε = 0, same grid, every component): what a cage
  /// around `surface` must not cut. Empty unless SplatProxyOptions::core.
  Mesh core;
  Eigen::MatrixX3d centres;  ///< the selected centres inside `surface` (N×3)
  /// The Gaussians whose centres are not in `centres` (below the opacity threshold, too large,
  /// fringe, sparse, or in a dropped component), in increasing order.
  std::vector<Eigen::Index> left_out;
  SplatProxyStats stats;
};

/// Builds the proxy. Throws InvalidInput when no Gaussian is selected or the grid would be too large.
SplatProxy splat_proxy(const Gaussians& g, const SplatProxyOptions& options = {});

}  // namespace sd
