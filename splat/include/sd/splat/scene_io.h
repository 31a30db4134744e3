#pragma once
/// \file Reading and writing Gaussian scenes: INRIA 3DGS PLY and antimatter15 `.splat`.
///
/// PLY ([3dgs-ply]): binary little/big endian and ASCII; properties in any order and of any
/// scalar type (converted to float); SH degree 0..3 inferred from the number of `f_rest_*`
/// properties (0, 9, 24 or 45; channel-major as INRIA writes them); unknown properties and header
/// comments are kept in `Gaussians::extras` / `comments` and written back bit-exactly.
/// Elements other than `vertex` are skipped on read.
///
/// `.splat` (antimatter15/splat): 32 bytes per Gaussian — float32 position ×3, float32 linear
/// scale ×3, uint8 RGBA (A = opacity·255, RGB = (0.5 + C0·f_dc)·255), uint8 quaternion (w,x,y,z)
/// stored as q·128+128. No SH beyond degree 0, no extras; quantization loses precision.
///
/// Errors are `sd::InvalidInput` naming the file and problem; counts are checked against the
/// file size before anything is allocated.
#include <sd/core/error.h>
#include <sd/splat/gaussians.h>

#include <filesystem>
#include <optional>

namespace sd {

/// Thrown by the readers when Gaussians hold NaN/Inf values or an all-zero quaternion (the
/// message counts them and names the first); ReadOptions::drop_invalid skips them instead.
class InvalidValues : public InvalidInput {
 public:
  using InvalidInput::InvalidInput;
};

/// How to read a scene.
struct ReadOptions {
  /// Drop Gaussians with NaN/Inf values or an all-zero quaternion instead of failing.
  bool drop_invalid = false;
};

/// What reading found: records read, records dropped as invalid, file size.
struct ReadStats {
  std::size_t read = 0;             ///< Gaussians in the file
  std::size_t dropped_nonfinite = 0;  ///< dropped for NaN/Inf (drop_invalid only)
  std::size_t dropped_zero_quaternion = 0;
  std::size_t file_bytes = 0;
};

/// How to write a scene (PLY format; the input's by default).
struct WriteOptions {
  /// PLY storage format; default: `Gaussians::source_format` (the format read).
  std::optional<PlyFormat> format;
  /// Write `nx ny nz` as zeros when the scene has no such extras (the INRIA layout has them).
  bool zero_normals_if_missing = true;
};

/// Reads a `.ply` or `.splat` file (by extension; `.ply` also by content). Throws InvalidInput
/// (InvalidValues for NaN/Inf or zero quaternions without drop_invalid) / IoError.
Gaussians read_gaussians(const std::filesystem::path& path, const ReadOptions& options = {});

/// A scene read with what the reader found.
struct LoadedScene {
  Gaussians gaussians;
  ReadStats stats;
};
/// read_gaussians with the reading figures (records read and dropped, file size).
LoadedScene load_gaussians(const std::filesystem::path& path, const ReadOptions& options = {});

/// Writes `.ply` (INRIA property order, extras after them; nx/ny/nz in their INRIA place) or
/// `.splat` by extension. Atomic. Throws InvalidInput for an inconsistent scene, IoError on I/O.
void write_gaussians(const std::filesystem::path& path, const Gaussians& g, const WriteOptions& options = {});

/// True when the PLY header at `path` has the properties of a 3DGS scene (x, f_dc_0, opacity,
/// scale_0, rot_0); false for other PLY files (e.g. meshes). Throws IoError if unreadable.
bool is_gaussian_ply(const std::filesystem::path& path);

/// True when a header comment marks the scene as trained with mip-splatting's 3D filter
/// ("SplatRenderMode: mip"): render it with RasterOptions::antialiased.
bool marked_mip_splatting(const Gaussians& g);

}  // namespace sd
