#pragma once
/// \file Regions of a mesh for partial cages ([seed-cage] Fig. 12): a subset of vertices given by
/// indices, a sphere or a box, and the faces it selects.
#include <sd/core/mesh/mesh.h>

#include <filesystem>
#include <string>
#include <vector>

namespace sd {

/// A region of a mesh: which vertices an edit moves or a partial cage encloses (parse_region
/// reads the text form that command lines and edit files use).
struct Region {
  enum class Kind {
    All,      ///< every vertex
    Sphere,   ///< |v − center| ≤ radius
    Box,      ///< lo ≤ v ≤ hi per axis (corners in any order)
    Plane,    ///< n·v ≥ d, n = `normal` (need not be unit), d = `offset` in the same units
    Indices,  ///< the vertices listed in `indices` (0-based)
  };
  Kind kind = Kind::All;
  Eigen::Vector3d center = Eigen::Vector3d::Zero(), lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 0, offset = 0;
  std::vector<long long> indices;
  std::string name = "region";  ///< names the region in messages (e.g. the text it was parsed from)
};

/// Parses a region specification:
///  - "sphere:cx,cy,cz,r", "box:x0,y0,z0,x1,y1,z1" (world coordinates),
///  - "plane:nx,ny,nz,d": the vertices with n·v ≥ d (n need not be unit; d in the same units),
///  - "all",
///  - "indices:3,8,12" (0-based, inline) or "indices:FILE" with whitespace/comma-separated vertex
///    indices, or a JSON file holding a list of indices, {"vertices": [...]},
///    {"sphere": [cx,cy,cz,r]} or {"box": [x0,..,z1]}.
/// A relative FILE is found in `base` (an edit file's folder; empty: the working directory).
/// Throws InvalidInput naming the specification (or file) and the problem. Index ranges are
/// checked by select_region against the mesh.
Region parse_region(const std::string& spec, const std::filesystem::path& base = {});

/// The vertex mask `region` selects on `mesh`. Throws InvalidInput naming region.name for a
/// non-positive radius, a zero plane normal or an index out of range.
std::vector<bool> select_region(const Mesh& mesh, const Region& region);

/// The faces whose three vertices are all selected, as a mesh of its own (vertices re-indexed).
/// Throws InvalidInput when no face is selected.
Mesh region_submesh(const Mesh& mesh, const std::vector<bool>& selected);

}  // namespace sd
