#pragma once
/// \file What cage coordinates need of a cage.
#include <sd/core/mesh/mesh.h>

#include <string>

namespace sd {

/// Checks that `cage` is a closed, manifold, consistently oriented triangle mesh with positive
/// volume and no degenerate faces; throws InvalidInput naming `what` otherwise.
void check_cage(const Mesh& cage, const std::string& what = "cage");

/// Checks that `target` is an edit of the rest cage `rest` (already checked with check_cage):
/// the same vertex count, the same faces in the same order, finite coordinates. Throws
/// InvalidInput naming `target_name` and `rest_name` ("edit.obj has 310 vertices, cage.obj has 312").
void check_cage_target(const Mesh& rest, const Mesh& target, const std::string& rest_name = "cage",
                       const std::string& target_name = "target");

}  // namespace sd
