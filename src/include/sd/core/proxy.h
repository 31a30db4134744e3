#pragma once
/// \file Proxies: a closed, manifold, intersection-free surface around messy input (open meshes,
/// several components, non-manifold or self-intersecting soups), for the cage builder to
/// simplify. The construction of CageNet (seed 001): the ε level set of the unsigned distance to
/// the input, meshed by marching tetrahedra, with the components that lie inside the input
/// (winding number ≥ ½) removed, so only the outer offset remains.
#include <sd/core/mesh.h>

namespace sd {

struct ProxyOptions {
  double offset = 0.01;  ///< ε, relative to the input's bounding-box diagonal
  double step = 0.6;     ///< grid step relative to ε (finer: tighter, slower)
};

struct ProxyStats {
  double offset = 0, step = 0;  ///< absolute values used
  std::size_t grid_points = 0, components_kept = 0, components_removed = 0;
};

/// Builds the outer ε-offset of `input` (which needs faces, nothing else). The result is closed,
/// manifold and outward and lies about ε outside the input. Throws InvalidInput for an empty
/// mesh or a grid over 2^31 points.
Mesh offset_proxy(const Mesh& input, const ProxyOptions& options = {}, ProxyStats* stats = nullptr);

}  // namespace sd
