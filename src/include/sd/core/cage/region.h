#pragma once
/// \file Regions of a mesh for partial cages (seed paper Fig. 12): a subset of vertices given by
/// indices, a sphere or a box, and the faces it selects.
#include <sd/core/mesh/mesh.h>

#include <string>
#include <vector>

namespace sd {

/// Parses a region specification and returns the selected vertex mask:
///  - "sphere:cx,cy,cz,r", "box:x0,y0,z0,x1,y1,z1" (world coordinates),
///  - "plane:nx,ny,nz,d": the vertices with n·v ≥ d (n need not be unit; d in the same units),
///  - "all",
///  - "indices:3,8,12" (0-based, inline) or "indices:FILE" with whitespace/comma-separated vertex
///    indices, or a JSON file holding a list of indices, {"vertices": [...]},
///    {"sphere": [cx,cy,cz,r]} or {"box": [x0,..,z1]}.
/// Throws InvalidInput naming the specification (or file) and the problem.
std::vector<bool> select_region(const Mesh& mesh, const std::string& spec);

/// The faces whose three vertices are all selected, as a mesh of its own (vertices re-indexed).
/// Throws InvalidInput when no face is selected.
Mesh region_submesh(const Mesh& mesh, const std::vector<bool>& selected);

}  // namespace sd
