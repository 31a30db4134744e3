#pragma once
/// \file Checking the guarantees a cage must give (REFERENCE §5), with exact predicates (CGAL).
#include <sd/core/mesh.h>

#include <cstddef>
#include <string>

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

}  // namespace sd
