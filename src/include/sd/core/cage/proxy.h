#pragma once
/// \file Proxies: a closed, manifold, intersection-free surface around messy input (open meshes,
/// several components, non-manifold or self-intersecting soups), for the cage builder to
/// simplify. The construction of CageNet ([cage-filtering]): the ε level set of the unsigned distance to
/// the input, meshed by marching tetrahedra, with the components that lie inside the input
/// (winding number ≥ ½) removed, so only the outer offset remains.
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <functional>
#include <vector>

namespace sd {

/// Offset ε and grid step of an offset proxy.
struct ProxyOptions {
  /// ε, relative to the input's bounding-box diagonal: the finest offset (a vertex budget can make
  /// it larger).
  double offset = 0.01;
  /// Grid step relative to ε. 1.0 (the default) resolves the offset well enough for the cage (which
  /// is tightened against the input afterwards); finer grids give much larger proxies: 0.6 makes
  /// stanford-bunny's 232k vertices instead of 83k, 2.6× slower, and no tighter cage.
  double step = 1.0;
  /// Morphological closing of the offset set by a ball of this radius (relative to the diagonal):
  /// gaps, tunnels and hollows narrower than about twice it are filled, so a coarse cage is not
  /// held up by handles it cannot keep. Negative: automatic in build_cage (auto_closing of the
  /// cage's vertex count); none when offset_proxy is called with a negative value.
  double closing = -1;
  /// Vertex budget: when the proxy at `offset` would have more vertices than this, ε (and the grid
  /// step with it) grows until it has about this many — the collapse costs time per proxy vertex,
  /// and a cage of N vertices has no use for a proxy hundreds of times finer. Estimated from a probe
  /// at 2ε (vertices ∝ 1/ε²). 0: no budget; negative: automatic in build_cage
  /// (auto_proxy_budget of the cage's vertex count), none when offset_proxy is called with it.
  long max_vertices = -1;
};

/// The automatic proxy vertex budget for a cage of `vertices` vertices: 40 proxy vertices per cage
/// vertex, at least 10,000 (cow.obj at 300 vertices: ε from 1 % to 1.8 % of the diagonal, a 12k
/// instead of a 34k-vertex proxy, cagebuild 2.1 s → 0.9 s; see docs/tools/cagebuild.md).
long auto_proxy_budget(int vertices);

/// The automatic closing radius for a cage of `vertices` vertices, relative to the diagonal: such
/// a cage has edges of about diag/√N, and gaps and tunnels well below that are filled
/// (0.3/√N: 4.2 % of the diagonal at 50 vertices, 1.7 % at 300; 0.4 filled more than needed:
/// the flat captures' and the meshes' mean distances were larger, flat:2 at 100 vertices 1.52× its
/// Hausdorff distance at 200).
double auto_closing(int vertices);

/// What the proxy construction used and kept.
struct ProxyStats {
  double offset = 0, step = 0;  ///< absolute values used
  long budget = 0;              ///< the vertex budget applied (0: none)
  /// ε used / ε asked (ProxyOptions::offset): above 1 when the budget coarsened the proxy.
  double coarsened = 1;
  std::size_t grid_points = 0, components_kept = 0, components_removed = 0;
  double closing = 0;              ///< absolute closing radius (0: none)
  std::size_t closing_points = 0;  ///< grid points the closing added
};

/// A proxy surface and the figures of its construction.
struct OffsetProxy {
  Mesh surface;
  ProxyStats stats;
};

/// Builds the outer ε-offset of `input` (which needs faces, nothing else). The result is closed,
/// manifold and outward and lies about ε outside the input. Throws InvalidInput for an empty
/// mesh or a grid over 2^31 points.
OffsetProxy offset_proxy(const Mesh& input, const ProxyOptions& options = {});

/// Connected components of the faces (through shared vertices): label per face, `count` set.
std::vector<int> face_components(const Mesh& mesh, int& count);

/// The faces for which `keep(f)` holds, with unreferenced vertices dropped.
Mesh keep_faces(const Mesh& mesh, const std::function<bool(Eigen::Index)>& keep);

/// For a set of closed, disjoint components (a level set): keeps only the components that lie
/// outside every other one (|winding number| < ½), dropping void boundaries and anything nested
/// inside; also returns how many components were dropped.
struct OuterComponents {
  Mesh mesh;
  std::size_t removed = 0;
};
OuterComponents outermost_components(const Mesh& mesh);

}  // namespace sd
