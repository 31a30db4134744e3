#pragma once
/// \file Checking the guarantees a cage must give ([metrics]), with exact predicates (CGAL).
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace sd {

/// The guarantees of a cage, each decided with exact predicates.
struct CageVerification {
  bool closed = false, manifold = false, outward = false;
  bool self_intersecting = true;     ///< two non-adjacent cage faces intersect (exact predicates)
  bool intersects_input = true;      ///< a cage face intersects or touches an input face (exact)
  std::size_t vertices_outside = 0;  ///< input vertices (used by a face) with winding number < ½
  bool ok() const {
    return closed && manifold && outward && !self_intersecting && !intersects_input && vertices_outside == 0;
  }
  /// The first guarantee that fails, in words ("cage intersects itself"), or "all guarantees hold".
  std::string verdict() const;
};

/// Verifies `cage` against `input` (input may be open or messy; it only needs valid indices).
CageVerification verify_cage(const Mesh& cage, const Mesh& input);

/// Exact triangle–triangle intersection test (touching counts). `a`, `b`: 3 points × xyz.
bool triangles_intersect_exact(const double a[9], const double b[9]);

/// Exact test for two triangles with a common vertex, given first in both (a[0..2] == b[0..2]):
/// true when they meet anywhere else (for coplanar pairs: when their sectors at the vertex overlap).
bool triangles_meet_beyond_shared_vertex(const double a[9], const double b[9]);

/// Exact test for two triangles sharing the edge (v0, v1) (their first two points, in either
/// order): true when they are coplanar with the third points on the same side (a fold onto itself).
bool triangles_fold_on_shared_edge(const double a[9], const double b[9]);

/// Exact test of two faces of one mesh given with their vertex ids (`ida`, `idb`) and positions
/// (`pa`, `pb`: 3 points × xyz): true when they meet anywhere but where the mesh joins them. The
/// shared ids decide the test: none — any contact (triangles_intersect_exact); one — contact
/// beyond the shared vertex; two — a fold onto each other across the shared edge; three — the same
/// face twice (always a conflict). Used by the collapse (simplify.h) and the tightening.
bool faces_conflict(const int ida[3], const double pa[9], const int idb[3], const double pb[9]);

/// The first pair of faces of `mesh` (lower index first) that meet other than along the edge or at
/// the vertex they share (exact predicates, CGAL's self-intersection test); nullopt when there is
/// none, or when the faces do not form a valid polygon mesh (check that first).
std::optional<std::pair<int, int>> first_self_intersection(const Mesh& mesh);

/// Indices of cage faces that intersect or touch some input face (exact predicates, box-filtered).
std::vector<int> cage_faces_meeting_input(const Mesh& cage, const Mesh& input);

}  // namespace sd
