#pragma once
/// \file Checking the guarantees a cage must give (REFERENCE §5), with exact predicates (CGAL).
#include <sd/core/mesh.h>

#include <cstddef>
#include <string>
#include <vector>

namespace sd {

struct CageVerification {
  bool closed = false, manifold = false, outward = false;
  bool self_intersecting = true;    ///< two non-adjacent cage faces intersect (exact predicates)
  bool intersects_input = true;     ///< a cage face intersects or touches an input face (exact)
  std::size_t vertices_outside = 0; ///< input vertices with winding number < ½ (and not on the cage)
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

/// Indices of cage faces that intersect or touch some input face (exact predicates, box-filtered).
std::vector<int> cage_faces_meeting_input(const Mesh& cage, const Mesh& input);

/// Push-out post-treatment (seed 3.1.4) driven by exact tests: while some cage faces meet the
/// input, move their vertices outward along the faces' normals by `distance`, at most `rounds`
/// times. Returns the number of face pushes made.
std::size_t push_out_meeting_faces(Mesh& cage, const Mesh& input, double distance, int rounds = 8);

}  // namespace sd
