#pragma once
/// \file What cage coordinates need of a cage.
#include <sd/core/mesh/mesh.h>

#include <string>

namespace sd {

/// Checks that `cage` is a closed, manifold, consistently oriented triangle mesh with positive
/// volume and no degenerate faces; throws InvalidInput naming `what` otherwise.
void check_cage(const Mesh& cage, const std::string& what = "cage");

}  // namespace sd
