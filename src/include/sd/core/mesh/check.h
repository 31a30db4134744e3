#pragma once
/// \file Mesh validation and basic geometry: what a cage builder must know about its input.
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <string>
#include <vector>

namespace sd {

/// Topology and orientation of a mesh: boundary and non-manifold edges, components, volume, …
struct MeshReport {
  std::size_t vertices = 0, faces = 0;
  std::size_t unreferenced_vertices = 0;
  std::size_t degenerate_faces = 0;      ///< repeated index or zero area
  std::size_t boundary_edges = 0;        ///< edges with one face
  std::size_t nonmanifold_edges = 0;     ///< edges with more than two faces
  std::size_t nonmanifold_vertices = 0;  ///< vertices whose faces form more than one fan
  std::size_t misoriented_edges = 0;     ///< two-face edges traversed the same way by both faces
  std::size_t components = 0;            ///< connected components (through shared vertices)
  double signed_volume = 0;              ///< Σ over faces of det(a, b, c)/6

  bool closed() const { return boundary_edges == 0 && nonmanifold_edges == 0; }
  bool manifold() const { return nonmanifold_edges == 0 && nonmanifold_vertices == 0; }
  bool oriented() const { return misoriented_edges == 0; }
  /// Closed, manifold, consistently oriented with positive volume and no degenerate faces.
  bool is_closed_outward_manifold() const {
    return closed() && manifold() && oriented() && degenerate_faces == 0 && signed_volume > 0;
  }
  /// One line: "12 vertices, 20 faces, closed, manifold, oriented, 1 component, volume 1.2".
  std::string summary() const;
};

/// Topology and orientation report. Faces must reference existing vertices (throws InvalidInput).
MeshReport check_mesh(const Mesh& mesh);

/// Unit face normals (#F×3, zero rows for degenerate faces) and face areas (#F).
Eigen::MatrixX3d face_normals(const Mesh& mesh);
Eigen::VectorXd face_areas(const Mesh& mesh);
/// Area-weighted vertex normals (#V×3, unit; zero for isolated vertices).
Eigen::MatrixX3d vertex_normals(const Mesh& mesh);
/// Connected components through shared vertices: `component[v]` for every vertex (an
/// unreferenced vertex is a component of its own), numbered 0.. in order of each component's
/// lowest vertex. Returns the number of components. Throws InvalidInput for out-of-range faces.
int vertex_components(const Mesh& mesh, std::vector<int>& component);
/// Axis-aligned bounding box of the referenced and unreferenced vertices alike.
void bounding_box(const Mesh& mesh, Eigen::Vector3d& lo, Eigen::Vector3d& hi);

}  // namespace sd
