#pragma once
/// \file Triangle meshes: the shared `V, F` representation and Wavefront OBJ input/output.
///
/// `V` is #V×3 (double, one vertex per row), `F` is #F×3 (int, zero-based vertex indices,
/// counter-clockwise seen from outside for closed meshes).
#include <Eigen/Core>
#include <filesystem>
#include <vector>

namespace sd {

struct Mesh {
  Eigen::MatrixX3d V;
  Eigen::MatrixX3i F;
};

/// Builds a mesh from flat lists: xyz triples and vertex-index triples.
Mesh mesh_from_lists(const std::vector<double>& xyz, const std::vector<int>& tris);

/// Reads `v` and `f` records of an OBJ file (polygons are fan-triangulated, `vt`/`vn`/`o`/`g`/`s`
/// and other records are ignored, negative indices are relative as the format defines).
/// Throws InvalidInput naming the file and line for malformed records and out-of-range indices.
Mesh read_obj(const std::filesystem::path& path);

/// Writes `v` and `f` records (1-based) atomically. Throws IoError.
void write_obj(const std::filesystem::path& path, const Mesh& mesh);

}  // namespace sd
