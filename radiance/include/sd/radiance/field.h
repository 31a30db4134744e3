#pragma once
/// \file The radiance field of [instant-ngp]: hash encoding → density MLP (1 hidden layer) with
/// 16 outputs, σ = trunc_exp(first output); colour MLP (2 hidden layers) on [those 16 outputs,
/// the 16 real SH basis values of the view direction (bands 0–3, tiny-cuda-nn's "degree 4")],
/// sigmoid RGB. Positions are in the unit cube (the dataset's box mapped to [0, 1]³).
#include <sd/radiance/hash_grid.h>
#include <sd/radiance/mlp.h>

#include <cstdint>
#include <vector>

namespace sd {

/// Sizes of the radiance field: its hash grid and the two MLPs.
struct FieldConfig {
  HashGridConfig grid;
  int density_hidden = 64;
  int geometry_features = 16;  ///< density MLP outputs (the first is log density)
  int colour_hidden = 64;
  int colour_layers = 2;
};

/// The field: density σ(x) and colour c(x, d), with forward and backward passes over batches.
class RadianceField {
 public:
  static constexpr int kDirFeatures = 16;

  RadianceField(const FieldConfig& config, std::uint64_t seed);

  /// Parameter counts of a configuration (validated as the constructor does), without allocating.
  struct Sizes {
    std::size_t grid = 0, density = 0, colour = 0;
  };
  static Sizes parameter_counts(const FieldConfig& config);
  const FieldConfig& config() const { return config_; }
  HashGrid& grid() { return grid_; }
  const HashGrid& grid() const { return grid_; }
  Mlp& density_mlp() { return density_; }
  Mlp& colour_mlp() { return colour_; }
  const Mlp& density_mlp() const { return density_; }
  const Mlp& colour_mlp() const { return colour_; }

  /// What forward keeps for backward (reused between calls).
  struct Batch {
    std::vector<float> x;              // n×3
    RowMatrixXf enc, col_in, col_out;  // col_in: the density MLP's outputs, then the SH values
    Mlp::Tape density_tape, colour_tape;
  };
  /// σ (n) and RGB (n×3) at n positions x (n×3, unit cube) seen along unit directions d (n×3).
  void forward(const float* x, const float* d, std::size_t n, float* sigma, float* rgb, Batch& batch,
               int threads = 0) const;
  /// Density only (for the occupancy grid): σ at n positions.
  void density(const float* x, std::size_t n, float* sigma, int threads = 0) const;

  struct Gradients {
    std::vector<float> grid, density, colour;
    std::vector<std::uint8_t>
        touched;  ///< hash entries that received a gradient (kept only when non-empty; reset() sizes it)
    void reset(const RadianceField& f);
  };
  /// Adds ∂loss/∂parameters given ∂loss/∂σ (n) and ∂loss/∂rgb (n×3) for the last forward batch.
  void backward(const Batch& batch, const float* d_sigma, const float* d_rgb, Gradients& g, int threads = 0) const;

 private:
  FieldConfig config_;
  HashGrid grid_;
  Mlp density_, colour_;
};

}  // namespace sd
