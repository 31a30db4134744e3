#pragma once
/// \file Triangle meshes with texture coordinates: OBJ `vt` records and `f v/vt` corners, the
/// `mtllib`/`usemtl` material and its `map_Kd` texture.
#include <sd/core/mesh/mesh.h>

#include <filesystem>
#include <string>

namespace sd {

/// A mesh with per-corner texture coordinates (seams split UVs, not vertices).
struct TexturedMesh {
  Mesh mesh;
  Eigen::MatrixX2d uv;            ///< the `vt` records (u, v), v up as OBJ stores it
  Eigen::MatrixX3i fuv;           ///< per face corner: a row of `uv`, −1 where the corner has none
  std::filesystem::path mtl;      ///< the `mtllib` file resolved against the OBJ's folder; empty if none
  std::string material;           ///< the first `usemtl` name
  std::filesystem::path texture;  ///< that material's `map_Kd` resolved against the MTL's folder; empty if none

  /// True when every corner of face f has texture coordinates.
  bool face_textured(Eigen::Index f) const {
    return fuv.rows() > f && fuv(f, 0) >= 0 && fuv(f, 1) >= 0 && fuv(f, 2) >= 0;
  }
};

/// Reads an OBJ with its `vt` and `f v/vt/vn` corners (polygons fan-triangulated, like read_obj),
/// the first `mtllib` and `usemtl`, and the material's `map_Kd` when the MTL file exists (a
/// missing MTL or texture leaves the paths set but the file absent: check before reading).
/// Throws InvalidInput naming the file and line for malformed records or indices.
TexturedMesh read_textured_obj(const std::filesystem::path& path);

/// Writes `v`, `vt` and `f v/vt` (corners without texture coordinates written as `v`; a face
/// with a corner lacking them is written without any), and, when `texture` is not empty, an MTL
/// file beside the OBJ (same stem, `.mtl`) with one material whose `map_Kd` is the texture's path
/// relative to that folder (absolute when it has no relative form). Both atomic.
void write_textured_obj(const std::filesystem::path& path, const TexturedMesh& mesh,
                        const std::filesystem::path& texture);

}  // namespace sd
