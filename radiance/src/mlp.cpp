#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/mlp.h>
#include <sd/splat/rasterizer.h>  // simd_supported
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "mlp_kernels_table.h"

namespace sd {

std::size_t Mlp::parameter_count(const std::vector<int>& widths) {
  if (widths.size() < 2) throw InvalidInput("mlp: needs at least an input and an output width");
  for (int w : widths)
    if (w < 1 || w > 4096) throw InvalidInput("mlp: layer width " + std::to_string(w) + " out of range");
  std::size_t total = 0;
  for (std::size_t k = 0; k + 1 < widths.size(); ++k)
    total += static_cast<std::size_t>(widths[k]) * static_cast<std::size_t>(widths[k + 1]);
  return total;
}

Mlp::Mlp(std::vector<int> widths, std::uint64_t seed) : widths_(std::move(widths)) {
  (void)parameter_count(widths_);  // validates
  Rng rng(seed);
  std::size_t total = 0;
  for (std::size_t k = 0; k + 1 < widths_.size(); ++k) {
    offsets_.push_back(total);
    total += static_cast<std::size_t>(widths_[k]) * static_cast<std::size_t>(widths_[k + 1]);
  }
  params_.resize(total);
  for (std::size_t k = 0; k + 1 < widths_.size(); ++k) {
    const double bound = std::sqrt(6.0 / (widths_[k] + widths_[k + 1]));
    const std::size_t end = k + 2 < widths_.size() ? offsets_[k + 1] : total;
    for (std::size_t j = offsets_[k]; j < end; ++j) params_[j] = static_cast<float>(rng.uniform(-bound, bound));
  }
}

namespace {
// Rows are processed in fixed blocks, in parallel; per-block partial sums are added in block
// order, so results do not depend on the number of threads.
constexpr Eigen::Index kBlock = 2048;
template <class F>
void for_blocks(Eigen::Index n, const F& body) {
  const Eigen::Index blocks = (n + kBlock - 1) / kBlock;
  tbb::parallel_for(
      tbb::blocked_range<Eigen::Index>(0, blocks, 1),
      [&](const tbb::blocked_range<Eigen::Index>& r) {
        for (Eigen::Index b = r.begin(); b != r.end(); ++b) body(b, b * kBlock, std::min(kBlock, n - b * kBlock));
      },
      tbb::simple_partitioner());
}
}  // namespace

namespace {
using mlp_impl::KernelTable;
const KernelTable*& current() {
  static const KernelTable* k = simd_supported(SimdLevel::Avx512) ? &mlp_impl::kAvx512
                                : simd_supported(SimdLevel::Avx2) ? &mlp_impl::kAvx2
                                                                  : &mlp_impl::kBaseline;
  return k;
}
const KernelTable& kernels() { return *current(); }
}  // namespace

const char* use_mlp_kernels(MlpKernels which) {
  const bool avx2 = simd_supported(SimdLevel::Avx2), avx512 = simd_supported(SimdLevel::Avx512);
  if (which == MlpKernels::Avx2 && !avx2) throw InvalidInput("this CPU has no AVX2 + FMA for the MLP kernels");
  if (which == MlpKernels::Avx512 && !avx512) throw InvalidInput("this CPU has no AVX-512 for the MLP kernels");
  switch (which) {
    case MlpKernels::Baseline:
      current() = &mlp_impl::kBaseline;
      break;
    case MlpKernels::Avx2:
      current() = &mlp_impl::kAvx2;
      break;
    case MlpKernels::Avx512:
      current() = &mlp_impl::kAvx512;
      break;
    case MlpKernels::Auto:
      current() = avx512 ? &mlp_impl::kAvx512 : avx2 ? &mlp_impl::kAvx2 : &mlp_impl::kBaseline;
      break;
  }
  return current()->name;
}

void Mlp::forward(const RowMatrixXf& in, RowMatrixXf& out, Tape& tape) const {
  if (in.cols() != inputs())
    throw InvalidInput("mlp: input has " + std::to_string(in.cols()) + " columns, expected " +
                       std::to_string(inputs()));
  out.resize(in.rows(), outputs());
  forward(in.data(), in.rows(), out.data(), static_cast<std::size_t>(outputs()), tape);
}

void Mlp::forward(const float* in, Eigen::Index n, float* out, std::size_t out_stride, Tape& tape) const {
  if (out_stride < static_cast<std::size_t>(outputs())) throw InvalidInput("mlp: output rows overlap");
  const std::size_t layers = widths_.size() - 1;
  tape.in = in, tape.rows = n;
  tape.a.resize(layers);
  for (std::size_t k = 1; k < layers; ++k) tape.a[k].resize(n, widths_[k]);
  // Each layer's weights transposed (inputs × outputs), so a row of the output is a sum of rows;
  // a narrow last layer (the colour) takes dot products with the rows of the weights instead.
  std::vector<std::vector<float>> wt(layers);
  for (std::size_t k = 0; k < layers; ++k) {
    const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
    if (out_w < 8) continue;
    wt[k].resize(in_w * out_w);
    for (std::size_t j = 0; j < out_w; ++j)
      for (std::size_t c = 0; c < in_w; ++c) wt[k][c * out_w + j] = params_[offsets_[k] + j * in_w + c];
  }
  const KernelTable& K = kernels();
  for_blocks(n, [&](Eigen::Index, Eigen::Index r0, Eigen::Index rn) {
    const std::size_t rows = static_cast<std::size_t>(rn);
    const float* src = in + static_cast<std::size_t>(r0) * static_cast<std::size_t>(inputs());
    thread_local std::vector<float> staged;  // the last layer's rows when `out` is strided
    for (std::size_t k = 0; k < layers; ++k) {
      const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
      const bool hidden = k + 1 < layers;
      float* dst = hidden                ? tape.a[k + 1].data() + static_cast<std::size_t>(r0) * out_w
                   : out_stride == out_w ? out + static_cast<std::size_t>(r0) * out_w
                                         : (staged.resize(rows * out_w), staged.data());
      if (out_w < 8)
        K.rows_dot(src, rows, in_w, &params_[offsets_[k]], out_w, dst);
      else
        K.rows_times(src, rows, in_w, wt[k].data(), out_w, out_w, dst);
      if (hidden)  // ReLU on hidden layers
        for (std::size_t j = 0; j < rows * out_w; ++j) dst[j] = std::max(dst[j], 0.0f);
      else if (out_stride != out_w)
        for (std::size_t i = 0; i < rows; ++i)
          std::copy(dst + i * out_w, dst + (i + 1) * out_w, out + (static_cast<std::size_t>(r0) + i) * out_stride);
      src = dst;
    }
  });
}

void Mlp::backward(const Tape& tape, const RowMatrixXf& d_out, float* grad, RowMatrixXf* d_in, int d_in_columns) const {
  const std::size_t layers = widths_.size() - 1;
  const Eigen::Index n = d_out.rows();
  if (n != tape.rows || d_out.cols() != outputs())
    throw InvalidInput("mlp: the output gradient does not match the forward pass");
  const std::size_t in_cols =
      d_in_columns < 0 ? static_cast<std::size_t>(inputs()) : static_cast<std::size_t>(d_in_columns);
  if (in_cols > static_cast<std::size_t>(inputs())) throw InvalidInput("mlp: more input gradient columns than inputs");
  const Eigen::Index blocks = (n + kBlock - 1) / kBlock;
  std::vector<std::vector<float>> partial(static_cast<std::size_t>(blocks));
  if (d_in) d_in->resize(n, static_cast<Eigen::Index>(in_cols));
  const KernelTable& K = kernels();
  for_blocks(n, [&](Eigen::Index b, Eigen::Index r0, Eigen::Index rn) {
    std::vector<float>& pg = partial[static_cast<std::size_t>(b)];
    pg.assign(params_.size(), 0.0f);
    const std::size_t rows = static_cast<std::size_t>(rn);
    thread_local std::vector<float> buf[2];
    const float* d = d_out.data() + static_cast<std::size_t>(r0) * static_cast<std::size_t>(outputs());
    int next = 0;
    for (std::size_t k = layers; k-- > 0;) {
      const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
      const float* a = (k == 0 ? tape.in : tape.a[k].data()) + static_cast<std::size_t>(r0) * in_w;
      K.add_outer(d, rows, out_w, a, in_w, pg.data() + offsets_[k]);
      if (k == 0) {
        if (d_in && in_cols > 0)
          K.rows_times(d, rows, out_w, &params_[offsets_[k]], in_w, in_cols,
                       d_in->data() + static_cast<std::size_t>(r0) * in_cols);
        break;
      }
      std::vector<float>& prev = buf[next];
      next ^= 1;
      prev.resize(rows * in_w);
      K.rows_times(d, rows, out_w, &params_[offsets_[k]], in_w, in_w, prev.data());
      for (std::size_t j = 0; j < rows * in_w; ++j) prev[j] = a[j] > 0.0f ? prev[j] : 0.0f;  // ReLU'
      d = prev.data();
    }
  });
  for (const auto& pg : partial)
    for (std::size_t j = 0; j < params_.size(); ++j) grad[j] += pg[j];
}

void Adam::step(float* p, const float* g) {
  ++t_;
  const float b1 = o_.beta1, b2 = o_.beta2;
  const float c1 = 1.0f - static_cast<float>(std::pow(double(b1), double(t_)));
  const float c2 = 1.0f - static_cast<float>(std::pow(double(b2), double(t_)));
  const float step = o_.lr * std::sqrt(c2) / c1;
  for (std::size_t i = 0; i < m_.size(); ++i) {
    if (o_.skip_zero_gradients && g[i] == 0.0f) continue;
    const float gi = g[i] + o_.l2 * p[i];
    m_[i] = b1 * m_[i] + (1 - b1) * gi;
    v_[i] = b2 * v_[i] + (1 - b2) * gi * gi;
    p[i] -= step * m_[i] / (std::sqrt(v_[i]) + o_.epsilon * std::sqrt(c2));
  }
}

void Adam::set_state(std::uint64_t t, std::vector<float> m, std::vector<float> v) {
  if (m.size() != m_.size() || v.size() != v_.size()) throw InvalidInput("adam: state of the wrong size");
  t_ = t, m_ = std::move(m), v_ = std::move(v);
}

}  // namespace sd
