#pragma once
/// \file Which cage coordinates a deformation uses.

namespace sd {

/// Mean value coordinates (affine edits exact; the default) or Green coordinates (similarities
/// exact, shape-preserving: details keep their proportions under stretch; defined inside the cage
/// only).
enum class Coords { Mvc, Green };

}  // namespace sd
