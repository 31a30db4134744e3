#pragma once
/// \file Small fully connected networks for the radiance field ([instant-ngp]): like tiny-cuda-nn's
/// fully fused MLPs, no biases, ReLU on hidden layers, no output activation (the field applies
/// trunc_exp to density and a sigmoid to colour). Batched over rows with the SIMD kernels of
/// radiance/src/mlp_kernels.h, in fixed blocks of rows.
/// Weights are initialized uniformly in ±sqrt(6 / (fan_in + fan_out)) (Glorot).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace sd {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A bias-free fully connected network with ReLU hidden layers (float, row-major batches).
class Mlp {
 public:
  /// widths = {inputs, hidden..., outputs}; at least two entries.
  Mlp(std::vector<int> widths, std::uint64_t seed);
  /// Weights of a network of these widths (validated as the constructor does), without allocating.
  static std::size_t parameter_count(const std::vector<int>& widths);

  int inputs() const { return widths_.front(); }
  int outputs() const { return widths_.back(); }
  const std::vector<int>& widths() const { return widths_; }
  /// All weights, layer after layer, each layer row-major (outputs × inputs).
  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }

  /// What backward needs of a forward pass.
  struct Tape {
    const float* in = nullptr;  ///< the input rows (not copied: keep them until backward)
    Eigen::Index rows = 0;
    std::vector<RowMatrixXf> a;  ///< a[k], 0 < k < layers: hidden layer k's output after ReLU (a[0] unused)
  };
  /// out = f(in) for every row (in: N × inputs). Keeps what backward needs in `tape`; `in` must
  /// stay alive and unchanged until then.
  void forward(const RowMatrixXf& in, RowMatrixXf& out, Tape& tape) const;
  /// The same on raw rows: n rows of inputs() floats; output row i at out + i·out_stride.
  void forward(const float* in, Eigen::Index n, float* out, std::size_t out_stride, Tape& tape) const;
  /// Adds ∂loss/∂weights to `grad` (params().size()) given ∂loss/∂out; returns ∂loss/∂in in
  /// `d_in` when not null: its first d_in_columns columns (all when negative).
  void backward(const Tape& tape, const RowMatrixXf& d_out, float* grad, RowMatrixXf* d_in,
                int d_in_columns = -1) const;

 private:
  std::vector<int> widths_;
  std::vector<std::size_t> offsets_;  // first weight of each layer
  std::vector<float> params_;
};

/// Which dense kernels the MLPs use: the best this CPU runs (default), or a given one (tests
/// compare them; AVX2 and AVX-512 give the same results to the bit).
enum class MlpKernels { Auto, Baseline, Avx2, Avx512 };
/// Selects the kernels for all MLPs (not while one is running). Throws InvalidInput when the CPU
/// lacks the instructions. Returns the name of the kernels now in use.
const char* use_mlp_kernels(MlpKernels kernels);

/// exp with the gradient of exp(clamp(x, −15, 15)) (Instant-NGP's trunc_exp for density).
inline float trunc_exp(float x) { return std::exp(x); }
/// Derivative of trunc_exp: exp(x) with x clamped to [−15, 15] (the forward is not clamped).
inline float trunc_exp_grad(float x) { return std::exp(x < -15.0f ? -15.0f : x > 15.0f ? 15.0f : x); }

/// Adam (Kingma & Ba) over a flat parameter vector, as Instant-NGP trains: β = (0.9, 0.99),
/// ε = 1e-15, optional L2 on the parameters (MLP weights only), and sparse steps that skip
/// entries whose gradient is exactly zero this step (hash entries no sample touched) — their
/// moments are left as they were too.
struct AdamOptions {
  float lr = 1e-2f, beta1 = 0.9f, beta2 = 0.99f, epsilon = 1e-15f, l2 = 0.0f;
  bool skip_zero_gradients = false;
};

/// Adam over a flat parameter vector (β 0.9/0.99, ε 1e-15), optional L2, dense or sparse steps.
class Adam {
 public:
  explicit Adam(std::size_t n, AdamOptions options = {}) : o_(options), m_(n, 0.0f), v_(n, 0.0f) {}
  AdamOptions& options() { return o_; }
  std::uint64_t steps() const { return t_; }
  const std::vector<float>& first_moment() const { return m_; }
  const std::vector<float>& second_moment() const { return v_; }
  /// One step: params −= lr · m̂ / (√v̂ + ε) with the bias corrections of step t.
  void step(float* params, const float* grad);
  /// Restores a saved state (checkpoints).
  void set_state(std::uint64_t t, std::vector<float> m, std::vector<float> v);

 private:
  AdamOptions o_;
  std::vector<float> m_, v_;
  std::uint64_t t_ = 0;
};

}  // namespace sd
