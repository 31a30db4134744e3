#pragma once
/// \file Triangle meshes: the shared `V, F` representation (file formats: mesh/io.h).
///
/// `V` is #V×3 (double, one vertex per row), `F` is #F×3 (int, zero-based vertex indices,
/// counter-clockwise seen from outside for closed meshes).
#include <Eigen/Core>
#include <utility>
#include <vector>

namespace sd {

/// A triangle mesh: V (#V×3 double), F (#F×3 int, zero-based).
struct Mesh {
  Eigen::MatrixX3d V;
  Eigen::MatrixX3i F;
};

/// Builds a mesh from flat lists: xyz triples and vertex-index triples.
Mesh mesh_from_lists(const std::vector<double>& xyz, const std::vector<int>& tris);

/// The axis-aligned box [lo, hi] as a closed outward cage: 8 vertices, 12 triangles. Throws
/// InvalidInput unless lo < hi on every axis.
Mesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

/// The mesh's distinct edges (a < b), in increasing order of (a, b).
std::vector<std::pair<int, int>> mesh_edges(const Mesh& mesh);

}  // namespace sd
