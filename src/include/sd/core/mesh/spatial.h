#pragma once
/// \file Spatial queries on a triangle mesh through an Embree BVH: closest point, ray casting,
/// inside/outside. Embree stays inside spatial.cpp. A `MeshIndex` is immutable after
/// construction and safe to query from many threads at once.
#include <sd/core/mesh/mesh.h>

#include <limits>
#include <memory>
#include <vector>

namespace sd {

/// Spatial queries on a fixed triangle mesh (Embree BVH inside): closest points, rays, inside tests.
class MeshIndex {
 public:
  /// Builds the BVH (Embree works in float; distances are recomputed in double). Throws
  /// InvalidInput for a mesh without faces, IoError if Embree cannot start.
  explicit MeshIndex(const Mesh& mesh);
  /// With `fast_build`, a BVH built several times faster (Embree's low build quality) and a little
  /// slower to query: for a mesh queried a few times per vertex and then dropped.
  MeshIndex(const Mesh& mesh, bool fast_build);
  ~MeshIndex();
  MeshIndex(const MeshIndex&) = delete;
  MeshIndex& operator=(const MeshIndex&) = delete;

  struct Closest {
    Eigen::Vector3d point;
    int face = -1;
    double distance = std::numeric_limits<double>::infinity();
  };
  /// Closest point of the mesh surface to p.
  Closest closest_point(const Eigen::Vector3d& p) const;
  /// The same, the search starting from face `hint_face`'s distance (a face near p, e.g. the
  /// answer for a neighbouring point, makes the query several times faster; −1 for none).
  Closest closest_point(const Eigen::Vector3d& p, int hint_face) const;

  struct Hit {
    bool hit = false;
    double t = std::numeric_limits<double>::infinity();
    int face = -1;
  };
  /// First intersection of the ray origin + t·dir, t in (0, tmax].
  Hit ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
          double tmax = std::numeric_limits<double>::infinity()) const;
  /// The same for t in [tmin, tmax] (tmin > 0 steps over the faces at the origin).
  Hit ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tmax, double tmin) const;

  /// Faces whose bounding boxes reach the ball of radius `r` around `center` (a superset of the
  /// faces within `r`), appended to `out`.
  void faces_near(const Eigen::Vector3d& center, double r, std::vector<int>& out) const;
  /// Number of surface crossings along the ray (all hits, not only the first).
  int crossings(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const;

  /// Inside test for closed meshes: majority of the crossing parities along 5 fixed directions
  /// (robust to rays grazing edges); open or messy meshes should use winding numbers instead.
  bool inside(const Eigen::Vector3d& p) const;

  const Mesh& mesh() const { return mesh_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Mesh mesh_;
};

}  // namespace sd
