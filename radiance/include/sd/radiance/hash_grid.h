#pragma once
/// \file Multiresolution hash encoding (Müller et al. 2022, Instant-NGP), exactly as [instant-ngp]
/// and tiny-cuda-nn's grid encoding:
///  - L levels, F features per entry, at most T = 2^log2_table entries per level;
///    b = exp((ln N_max − ln N_min) / (L − 1)); level l: scale = N_min·b^l − 1,
///    resolution = ⌈scale⌉ + 1, pos = x·scale + 0.5 for x ∈ [0, 1]³, trilinear over the 8 corners;
///  - a level's table holds min(T, res³ rounded up to a multiple of 8) entries; it is indexed
///    densely (x + y·res + z·res²) while res³ fits in it, otherwise by the spatial hash
///    (x·1) ⊕ (y·2654435761) ⊕ (z·805459861) in uint32 arithmetic; either way modulo its size;
///  - parameters initialized uniformly in ±1e-4.
/// Forward and backward (gradient scatter-add into the touched entries), float32, batched over
/// points, level after level. Forward is multi-threaded over fixed ranges of points; backward
/// gives threads whole levels, so every entry receives its contributions in point order: results
/// do not depend on the thread count or scheduling.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace sd {

/// Levels, features per level, table size (log2) and the coarsest/finest resolutions.
struct HashGridConfig {
  int levels = 16;
  int features = 2;
  int log2_table = 19;
  int base_resolution = 16;   ///< N_min
  int max_resolution = 2048;  ///< N_max (finest level)
};

/// The encoding's parameters (one table per level) with batched forward and scatter-add backward.
class HashGrid {
 public:
  static constexpr std::uint32_t kPrimes[3] = {1u, 2654435761u, 805459861u};

  struct Level {
    double scale = 0;
    std::uint32_t resolution = 0;
    std::uint32_t size = 0;  ///< entries in this level's table
    std::size_t offset = 0;  ///< first entry of this level in params()
    bool dense = false;
  };

  /// Throws InvalidInput for a configuration out of range (levels 1..32, features 1..8,
  /// log2_table 4..24, 1 ≤ N_min ≤ N_max).
  HashGrid(const HashGridConfig& config, std::uint64_t seed);

  /// The levels a configuration gives (validated as the constructor does), without allocating
  /// the tables; `entries` receives their total.
  static std::vector<Level> layout(const HashGridConfig& config, std::size_t& entries);
  /// Floats of params() for a configuration (entries × features), without allocating them.
  static std::size_t parameter_count(const HashGridConfig& config);

  const HashGridConfig& config() const { return config_; }
  int output_dims() const { return config_.levels * config_.features; }
  const std::vector<Level>& levels() const { return levels_; }
  std::size_t entries() const { return entries_; }
  /// entries() × F floats, level by level, entry-major (the F features of an entry together).
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }

  /// Table entry of grid corner c at `level` (dense or hashed, modulo the level's size).
  std::uint32_t index(int level, const std::array<std::uint32_t, 3>& c) const;

  /// Features of n points (x: n×3 row-major, each coordinate in [0, 1]; outside is clamped) into
  /// out (n × L·F row-major, level-major: level l's F features at l·F).
  void encode(const float* x, std::size_t n, float* out, int threads = 0) const;

  /// Adds ∂loss/∂params to `grad` (entries()·F floats) given ∂loss/∂out (n × L·F) at the same
  /// points. When `touched` is not null, marks the entries that received a gradient (entries()).
  void backward(const float* x, std::size_t n, const float* d_out, float* grad,
                std::vector<std::uint8_t>* touched = nullptr, int threads = 0) const;

 private:
  HashGridConfig config_;
  std::vector<Level> levels_;
  std::size_t entries_ = 0;
  std::vector<float> params_;
};

}  // namespace sd
