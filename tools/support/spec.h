#pragma once
// Text specifications the tools accept, parsed into the library's typed options: regions of a
// mesh (`--region`, and region entries of JSON files) and cage edit operations (`--op`).
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>

#include <string>

namespace sd::tools {

/// Parses a region specification:
///  - "sphere:cx,cy,cz,r", "box:x0,y0,z0,x1,y1,z1" (world coordinates),
///  - "plane:nx,ny,nz,d": the vertices with n·v ≥ d (n need not be unit; d in the same units),
///  - "all",
///  - "indices:3,8,12" (0-based, inline) or "indices:FILE" with whitespace/comma-separated vertex
///    indices, or a JSON file holding a list of indices, {"vertices": [...]},
///    {"sphere": [cx,cy,cz,r]} or {"box": [x0,..,z1]}.
/// Throws InvalidInput naming the specification (or file) and the problem. Index ranges are
/// checked by select_region against the mesh.
Region parse_region(const std::string& spec);

/// "translate", "rotate", "scale", "bend", "twist". Throws InvalidInput naming `flag`.
EditOp parse_edit_op(const std::string& name, const std::string& flag = "--op");

}  // namespace sd::tools
