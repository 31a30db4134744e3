#pragma once
/// \file Pulling a finished cage in toward its input while every guarantee holds.
#include <sd/core/mesh/mesh.h>

#include <cstddef>

namespace sd {

/// Tightening post-treatment (not in the seed paper): each cage vertex, farthest first, moves
/// part of the way (½, ¼, ⅛) toward its closest input point — or, failing that, toward the
/// centroid of its ring when that brings it closer to the input — when that keeps every guarantee —
/// its new faces meet no input face and no other cage face (exact predicates, adjacent pairs
/// included), no face flips, the swept tetrahedra (old position, new position, umbrella edge)
/// hold no input vertex, and it stays at least `gap` from the input. Enclosure, non-intersection
/// and manifoldness are therefore kept move by move. Lowers the Hausdorff and mean distances of
/// cages whose collapse-time placement left vertices far out (tips). Returns the moves made.
std::size_t tighten_cage(Mesh& cage, const Mesh& input, double gap, int rounds = 4);

}  // namespace sd
