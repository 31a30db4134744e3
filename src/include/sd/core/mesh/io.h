#pragma once
/// \file Mesh files: OBJ, OFF, PLY (ASCII and binary) and STL (ASCII and binary), by extension.
///
/// All readers return the shared `V, F` representation (polygons fan-triangulated; STL's
/// per-facet vertices are merged when bit-identical). Errors are `sd::InvalidInput` naming the
/// file and the element; counts are checked against the file size before allocating.
/// Writers are atomic.
#include <sd/core/mesh/mesh.h>

#include <filesystem>
#include <string>
#include <vector>

namespace sd {

/// Reads .obj, .off, .ply or .stl (case-insensitive extension).
Mesh read_mesh(const std::filesystem::path& path);

/// Writes .obj, .off, .ply (binary little endian) or .stl (binary) by extension.
void write_mesh(const std::filesystem::path& path, const Mesh& mesh);

/// Individual formats.
/// Reads `v` and `f` records of an OBJ file (polygons are fan-triangulated, `vt`/`vn`/`o`/`g`/`s`
/// and other records are ignored, negative indices are relative as the format defines).
/// Throws InvalidInput naming the file and line for malformed records and out-of-range indices.
Mesh read_obj(const std::filesystem::path& path);

/// Writes `v` and `f` records (1-based) atomically. Throws IoError.
void write_obj(const std::filesystem::path& path, const Mesh& mesh);
/// OFF (also COFF/NOFF), PLY (ASCII or binary, `vertex` x y z and `face` vertex_indices) and
/// binary or ASCII STL (vertices welded). Throw InvalidInput naming the file and the problem.
Mesh read_off(const std::filesystem::path& path);
Mesh read_ply_mesh(const std::filesystem::path& path);
Mesh read_stl(const std::filesystem::path& path);
/// Per-vertex scalar properties of a PLY mesh beyond x, y and z, in file order (#V × names).
struct VertexAttributes {
  std::vector<std::string> names;
  Eigen::MatrixXd values;
};
/// read_ply_mesh, also returning the other scalar vertex properties (colours, normals, signals).
Mesh read_ply_mesh(const std::filesystem::path& path, VertexAttributes& attributes);
/// Writes a binary PLY with per-vertex colours (`colours` #V × 3 in [0, 1], written as uchar
/// red green blue; none when empty) and `attributes` (float, or int for a property named "label").
/// Throws InvalidInput for mismatched row counts or names that are not PLY identifiers.
void write_ply_mesh(const std::filesystem::path& path, const Mesh& mesh, const Eigen::MatrixX3d& colours,
                    const VertexAttributes& attributes);
/// Writers of the same formats (atomic; PLY binary little endian, STL binary).
void write_off(const std::filesystem::path& path, const Mesh& mesh);
void write_ply_mesh(const std::filesystem::path& path, const Mesh& mesh);
void write_stl(const std::filesystem::path& path, const Mesh& mesh);

}  // namespace sd
