#pragma once
/// \file Reading and writing Gaussian scenes in the formats the splat ecosystem shares.
///
/// PLY ([3dgs-ply]): binary little/big endian and ASCII; properties in any order and of any
/// scalar type (converted to float); SH degree 0..3 inferred from the number of `f_rest_*`
/// properties (0, 9, 24 or 45; channel-major as INRIA writes them); unknown properties and header
/// comments are kept in `Gaussians::extras` / `comments` and written back bit-exactly.
/// Elements other than `vertex` are skipped on read.
///
/// PlayCanvas compressed PLY (`x.compressed.ply` to write; read from any `.ply` with its layout):
/// 256-Gaussian chunks with float bounds, 11/10/11-bit positions and log-scales, smallest-three
/// 10-bit quaternions, 8-bit colour and opacity, 8-bit SH; written in Morton order (reordered).
///
/// Niantic SPZ (`.spz`): versions 2, 3 (gzip) and 4 (zstd streams) read; 3 written by default.
/// 24-bit fixed-point positions (1/4096 units), 8-bit everything else; RUB frame on disk,
/// converted to and from the PLY frame; the antialiased flag is the PLY comment
/// "SplatRenderMode: mip". Order kept; extras and other comments dropped.
///
/// PlayCanvas SOG version 2 (`.sog` zip, or an unbundled `meta.json` beside its WebP images):
/// read only (its SH palette needs a k-means fit; splat-transform writes it from a PLY).
///
/// `.splat` (antimatter15/splat): 32 bytes per Gaussian — float32 position ×3, float32 linear
/// scale ×3, uint8 RGBA (A = opacity·255, RGB = (0.5 + C0·f_dc)·255), uint8 quaternion (w,x,y,z)
/// stored as q·128+128. No SH beyond degree 0, no extras; quantization loses precision.
///
/// glb/glTF, ksplat, LCC and CSV are refused with the splat-transform command that converts them.
/// Errors are `sd::InvalidInput` naming the file and problem; counts are checked against the
/// file size before anything is allocated.
#include <sd/core/error.h>
#include <sd/splat/gaussians.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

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
  std::size_t read = 0;               ///< Gaussians in the file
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
  /// SPZ version written to `.spz`: 3 (gzip; every SPZ reader takes it), 4 (zstd) or 2.
  int spz_version = 3;
  /// For lossy formats, read the file back and measure what was lost (WriteSummary's errors).
  bool measure_loss = true;
};

/// What a write kept and lost. For the lossy formats the file is read back and compared with
/// the scene written (largest differences over all Gaussians; 0 for lossless PLY).
struct WriteSummary {
  std::string format;  ///< "ply", "compressed-ply", "spz" or "splat"
  bool lossy = false;
  bool reordered = false;  ///< the file holds the Gaussians in another order (compressed PLY)
  std::uint64_t bytes = 0;
  std::vector<std::string> dropped;  ///< what the format cannot hold (properties, SH bands, comments)
  double position = 0;               ///< scene units
  double position_relative = 0;      ///< position / the scene's bounding-box diagonal
  double rotation_deg = 0;           ///< angle between the quaternions
  double log_scale = 0;              ///< over finite log-scales
  double opacity = 0;                ///< activated, 0..1
  double colour = 0;                 ///< base colour C0·f_dc, 0..1
  double sh_rest = 0;                ///< SH coefficients of bands 1..3
  /// One line for the terminal: format, size, the errors, what was dropped.
  std::string describe() const;
};

/// Reads a scene in any of the formats above (by extension, and by content where it tells). Throws InvalidInput
/// (InvalidValues for NaN/Inf or zero quaternions without drop_invalid) / IoError.
Gaussians read_gaussians(const std::filesystem::path& path, const ReadOptions& options = {});

/// A scene read with what the reader found.
struct LoadedScene {
  Gaussians gaussians;
  ReadStats stats;
};
/// read_gaussians with the reading figures (records read and dropped, file size).
LoadedScene load_gaussians(const std::filesystem::path& path, const ReadOptions& options = {});

/// Writes by extension: `.ply` (INRIA property order, extras after them; nx/ny/nz in their INRIA
/// place), `.compressed.ply`, `.spz` or `.splat` (`.sog` is refused with the splat-transform
/// command). Atomic. Throws InvalidInput for an inconsistent scene or an unknown extension,
/// IoError on I/O. Returns what was kept and lost.
WriteSummary write_gaussians(const std::filesystem::path& path, const Gaussians& g, const WriteOptions& options = {});

/// The scene in the `.splat` layout, in memory (what write_gaussians writes to a `.splat` file).
std::vector<unsigned char> splat_bytes(const Gaussians& g);

/// True when read_gaussians takes the path by its name: .ply, .splat, .spz, .sog or meta.json.
bool is_scene_path(const std::filesystem::path& path);

/// "ply", "compressed-ply", "spz", "splat" for a path written by write_gaussians; "" otherwise.
std::string scene_format_name(const std::filesystem::path& path);

/// True when the PLY header at `path` has the properties of a 3DGS scene (x, f_dc_0, opacity,
/// scale_0, rot_0); false for other PLY files (e.g. meshes). Throws IoError if unreadable.
bool is_gaussian_ply(const std::filesystem::path& path);

/// True when a header comment marks the scene as trained with mip-splatting's 3D filter
/// ("SplatRenderMode: mip"): render it with RasterOptions::antialiased.
bool marked_mip_splatting(const Gaussians& g);

}  // namespace sd
