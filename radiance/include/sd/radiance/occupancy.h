#pragma once
/// \file Occupancy grid over the unit cube (Instant-NGP, [instant-ngp]): per cell an exponential
/// moving maximum of the density, value ← max(value · decay, σ(random point in the cell)), and a
/// cell is occupied while value · step ≥ min(threshold, the grid's mean of value · step) (an
/// optical thickness per marching step; the mean lets an untrained, thin field be skipped where
/// it is thinnest from the first update on).
/// Ray marching skips unoccupied cells.
#include <cstdint>
#include <vector>

namespace sd {

class RadianceField;

/// Grid resolution, EMA decay, density threshold and update schedule.
struct OccupancyOptions {
  int resolution = 64;
  float decay = 0.95f;
  float threshold = 0.01f;  ///< optical thickness σ·step below which a cell counts as empty
};

/// Cells of the unit cube that may hold density (skipped by ray marching when empty).
class OccupancyGrid {
 public:
  explicit OccupancyGrid(const OccupancyOptions& options = {});
  const OccupancyOptions& options() const { return o_; }
  int resolution() const { return o_.resolution; }
  /// Updates `fraction` of the cells (all when 1), chosen by `seed`, with the field's density.
  /// `step` is the marching step (unit-cube units).
  /// `cell_step_scale` (optional, one per cell) multiplies the step where steps differ by region.
  void update(const RadianceField& field, float step, double fraction, std::uint64_t seed, int threads = 0,
              const float* cell_step_scale = nullptr);
  /// Marks every cell occupied (before training has shaped the density).
  void fill();
  bool occupied(const float x[3]) const;
  bool occupied_cell(int i, int j, int k) const { return bits_[index(i, j, k)] != 0; }
  double occupied_fraction() const;
  const std::vector<float>& values() const { return values_; }
  const std::vector<std::uint8_t>& bits() const { return bits_; }
  /// Restores a saved state (checkpoints); sizes must match.
  void set_state(std::vector<float> values, std::vector<std::uint8_t> bits);

 private:
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * o_.resolution + j) * o_.resolution + i;
  }
  OccupancyOptions o_;
  std::vector<float> values_;
  std::vector<std::uint8_t> bits_;
  float step_ = 0;
};

}  // namespace sd
