#pragma once
// What the scene readers and writers share (one source file per format: scene_io.cpp for PLY and
// .splat, compressed_ply.cpp, spz.cpp, sog.cpp): the one-line errors, the value checks, and the
// per-format entry points load_gaussians / write_gaussians dispatch to. Internal to sd::splat.
#include <sd/core/error.h>
#include <sd/core/ply.h>
#include <sd/splat/scene_io.h>

#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>
#include <vector>

namespace sd::detail {

/// Throws InvalidInput "<path>: <what>".
[[noreturn]] void fail(const std::filesystem::path& p, const std::string& what);

/// NaN/Inf and zero quaternions: refused (InvalidValues) or dropped with drop_invalid; counted.
void check_values(Gaussians& g, const ReadOptions& options, ReadStats* report, const std::filesystem::path& path);

/// The arrays agree in length and the SH degree is 0..3 (InvalidInput otherwise).
void check_consistent(const std::filesystem::path& path, const Gaussians& g);

/// The whole file in memory, its size checked against `max_bytes` first (IoError / InvalidInput).
std::vector<unsigned char> read_whole_file(const std::filesystem::path& path, std::uint64_t max_bytes);

// ---- PlayCanvas compressed PLY (compressed_ply.cpp) ----

/// True when the header has PlayCanvas's compressed layout (`element chunk` + packed_* vertex).
bool is_compressed_ply(const PlyHeader& h);
/// Reads the body after the header (`in` positioned just past it; `remaining` bytes left).
Gaussians read_compressed_ply(std::istream& in, const PlyHeader& h, std::uint64_t remaining,
                              const std::filesystem::path& path, const ReadOptions& options, ReadStats* report);
/// Writes the compressed layout (Gaussians in Morton order, 256 per chunk). Returns the order:
/// row r of the file holds Gaussian order[r] of `g`.
std::vector<Eigen::Index> write_compressed_ply(const std::filesystem::path& path, const Gaussians& g);

// ---- Niantic SPZ (spz.cpp) ----

Gaussians read_spz(const std::filesystem::path& path, const ReadOptions& options, ReadStats* report);
/// Writes SPZ version 2, 3 (gzip) or 4 (zstd streams); order kept.
void write_spz(const std::filesystem::path& path, const Gaussians& g, int version);

// ---- PlayCanvas SOG (sog.cpp) ----

/// `.sog` (a zip of meta.json and WebP images) or an unbundled `meta.json` beside its images.
Gaussians read_sog(const std::filesystem::path& path, const ReadOptions& options, ReadStats* report);

}  // namespace sd::detail
