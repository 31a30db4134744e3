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

namespace sd {

std::size_t Mlp::parameter_count(const std::vector<int>& widths) {
  if (widths.size() < 2) throw InvalidInput("mlp: needs at least an input and an output width");
  for (int w : widths)
    if (w < 1 || w > 4096) throw InvalidInput("mlp: layer width " + std::to_string(w) + " out of range");
  std::size_t total = 0;
  for (std::size_t k = 0; k + 1 < widths.size(); ++k) total += static_cast<std::size_t>(widths[k]) * static_cast<std::size_t>(widths[k + 1]);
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
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, blocks, 1), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index b = r.begin(); b != r.end(); ++b) body(b, b * kBlock, std::min(kBlock, n - b * kBlock));
  }, tbb::simple_partitioner());
}
}  // namespace

namespace mlp_impl {
void rows_times_generic(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t q, float* out);
void add_outer_generic(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G);
void rows_times_avx2(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t q, float* out);
void add_outer_avx2(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G);
}  // namespace mlp_impl

namespace {
struct Kernels {
  void (*rows_times)(const float*, std::size_t, std::size_t, const float*, std::size_t, float*);
  void (*add_outer)(const float*, std::size_t, std::size_t, const float*, std::size_t, float*);
};
constexpr Kernels kBaseline{mlp_impl::rows_times_generic, mlp_impl::add_outer_generic};
constexpr Kernels kAvx2{mlp_impl::rows_times_avx2, mlp_impl::add_outer_avx2};
Kernels& current() {
  static Kernels k = simd_supported(SimdLevel::Avx2) ? kAvx2 : kBaseline;
  return k;
}
const Kernels& kernels() { return current(); }
}  // namespace

const char* use_mlp_kernels(MlpKernels which) {
  const bool avx2 = simd_supported(SimdLevel::Avx2);
  if (which == MlpKernels::Avx2 && !avx2) throw InvalidInput("this CPU has no AVX2 + FMA for the MLP kernels");
  const bool pick_avx2 = which == MlpKernels::Avx2 || (which == MlpKernels::Auto && avx2);
  current() = pick_avx2 ? kAvx2 : kBaseline;
  return pick_avx2 ? "avx2" : "baseline";
}

void Mlp::forward(const RowMatrixXf& in, RowMatrixXf& out, Tape& tape) const {
  if (in.cols() != inputs()) throw InvalidInput("mlp: input has " + std::to_string(in.cols()) + " columns, expected " + std::to_string(inputs()));
  const std::size_t layers = widths_.size() - 1;
  const Eigen::Index n = in.rows();
  tape.a.resize(layers + 1);
  tape.a[0] = in;
  for (std::size_t k = 0; k < layers; ++k) tape.a[k + 1].resize(n, widths_[k + 1]);
  // Each layer's weights transposed (inputs × outputs), so a row of the output is a sum of rows.
  std::vector<std::vector<float>> wt(layers);
  for (std::size_t k = 0; k < layers; ++k) {
    const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
    wt[k].resize(in_w * out_w);
    for (std::size_t j = 0; j < out_w; ++j)
      for (std::size_t c = 0; c < in_w; ++c) wt[k][c * out_w + j] = params_[offsets_[k] + j * in_w + c];
  }
  const Kernels& K = kernels();
  for_blocks(n, [&](Eigen::Index, Eigen::Index r0, Eigen::Index rn) {
    for (std::size_t k = 0; k < layers; ++k) {
      const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
      float* dst = tape.a[k + 1].data() + static_cast<std::size_t>(r0) * out_w;
      K.rows_times(tape.a[k].data() + static_cast<std::size_t>(r0) * in_w, static_cast<std::size_t>(rn), in_w, wt[k].data(), out_w, dst);
      if (k + 1 < layers)  // ReLU on hidden layers
        for (std::size_t j = 0; j < static_cast<std::size_t>(rn) * out_w; ++j) dst[j] = std::max(dst[j], 0.0f);
    }
  });
  out = tape.a[layers];
}

void Mlp::backward(const Tape& tape, const RowMatrixXf& d_out, float* grad, RowMatrixXf* d_in) const {
  const std::size_t layers = widths_.size() - 1;
  const Eigen::Index n = d_out.rows();
  const Eigen::Index blocks = (n + kBlock - 1) / kBlock;
  std::vector<std::vector<float>> partial(static_cast<std::size_t>(blocks));
  if (d_in) d_in->resize(n, inputs());
  const Kernels& K = kernels();
  for_blocks(n, [&](Eigen::Index b, Eigen::Index r0, Eigen::Index rn) {
    std::vector<float>& pg = partial[static_cast<std::size_t>(b)];
    pg.assign(params_.size(), 0.0f);
    const std::size_t rows = static_cast<std::size_t>(rn);
    std::vector<float> d(d_out.data() + static_cast<std::size_t>(r0) * static_cast<std::size_t>(outputs()),
                         d_out.data() + static_cast<std::size_t>(r0 + rn) * static_cast<std::size_t>(outputs()));
    std::vector<float> prev;
    for (std::size_t k = layers; k-- > 0;) {
      const std::size_t in_w = static_cast<std::size_t>(widths_[k]), out_w = static_cast<std::size_t>(widths_[k + 1]);
      const float* a = tape.a[k].data() + static_cast<std::size_t>(r0) * in_w;
      K.add_outer(d.data(), rows, out_w, a, in_w, pg.data() + offsets_[k]);
      if (k == 0 && !d_in) break;
      prev.resize(rows * in_w);
      K.rows_times(d.data(), rows, out_w, &params_[offsets_[k]], in_w, prev.data());
      if (k > 0)  // ReLU'
        for (std::size_t j = 0; j < rows * in_w; ++j) prev[j] = a[j] > 0.0f ? prev[j] : 0.0f;
      d.swap(prev);
    }
    if (d_in) std::copy(d.begin(), d.end(), d_in->data() + static_cast<std::size_t>(r0) * static_cast<std::size_t>(inputs()));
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
