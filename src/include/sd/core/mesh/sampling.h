#pragma once
/// \file Random points on a triangle mesh, uniform by area.
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <cstdint>

namespace sd {

/// Points on a surface with the unit normal and index of the face each lies on.
struct SurfaceSamples {
  Eigen::MatrixX3d points;   ///< N×3
  Eigen::MatrixX3d normals;  ///< N×3 unit face normals
  Eigen::VectorXi faces;     ///< N face indices
};

/// N points uniformly distributed by area over the triangles of `mesh`, deterministic for a seed.
SurfaceSamples sample_surface(const Mesh& mesh, std::size_t n, std::uint64_t seed);

}  // namespace sd
