#pragma once
/// \file A small z-buffer rasterizer for looking at meshes: textured faces (bilinear lookups),
/// per-vertex colours elsewhere, two-sided headlight shading. For previews, not for metrics.
#include <sd/core/image/image.h>
#include <sd/core/texture/textured_mesh.h>

#include <vector>

namespace sd {

/// A pinhole view: eye, the point looked at, up, vertical field of view.
struct MeshView {
  Eigen::Vector3d eye = Eigen::Vector3d(0, 0, 3), target = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::UnitY();
  double fov_y_degrees = 35;
  int width = 384, height = 384;
  /// A cutaway: faces whose centre c has clip_normal · c > clip_offset are not drawn (none when
  /// the normal is zero), to look inside a mesh.
  Eigen::Vector3d clip_normal = Eigen::Vector3d::Zero();
  double clip_offset = 0;
};

/// `count` views around the mesh's bounding box, 20° above the horizontal of `up`, at a distance
/// that fits the bounding sphere in the frame, the first looking along −z (from +z).
std::vector<MeshView> orbit_mesh_views(const Mesh& mesh, int count, int width, int height,
                                       const Eigen::Vector3d& up = Eigen::Vector3d::UnitY());

/// What colours a face: textured faces (every corner with texture coordinates, `texture` not
/// empty) sample the texture (wrapping, bilinear, v up); other faces interpolate `vertex_colours`
/// (#V × 3; grey when empty).
struct MeshShading {
  const Image* texture = nullptr;
  Eigen::MatrixX3d vertex_colours;
  std::array<float, 3> background{0.12f, 0.12f, 0.14f};
};

/// Renders the mesh (with `mesh.uv`/`mesh.fuv` when textured) from `view` into an RGB image.
Image render_mesh(const TexturedMesh& mesh, const MeshView& view, const MeshShading& shading);

/// The texture's colour at (u, v) (wrapping, bilinear; v = 0 is the image's bottom row).
Eigen::Vector3d sample_texture(const Image& texture, double u, double v);

}  // namespace sd
