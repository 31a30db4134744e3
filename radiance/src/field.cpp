#include <sd/core/error.h>
#include <sd/radiance/field.h>
#include <sd/splat/transport.h>

#include <algorithm>
#include <cmath>

namespace sd {

namespace {
std::vector<int> density_widths(const FieldConfig& c) {
  return {c.grid.levels * c.grid.features, c.density_hidden, c.geometry_features};
}
std::vector<int> colour_widths(const FieldConfig& c) {
  std::vector<int> w = {c.geometry_features + RadianceField::kDirFeatures};
  for (int k = 0; k < c.colour_layers; ++k) w.push_back(c.colour_hidden);
  w.push_back(3);
  return w;
}
}  // namespace

RadianceField::Sizes RadianceField::parameter_counts(const FieldConfig& c) {
  if (c.geometry_features < 1) throw InvalidInput("radiance field: geometry_features must be at least 1");
  if (c.colour_layers < 0 || c.colour_layers > 64) throw InvalidInput("radiance field: colour layers must be in 0..64");
  return {HashGrid::parameter_count(c.grid), Mlp::parameter_count(density_widths(c)),
          Mlp::parameter_count(colour_widths(c))};
}

RadianceField::RadianceField(const FieldConfig& c, std::uint64_t seed)
    : config_(c), grid_(c.grid, seed), density_(density_widths(c), seed + 1), colour_(colour_widths(c), seed + 2) {
  if (c.geometry_features < 1) throw InvalidInput("radiance field: geometry_features must be at least 1");
}

void RadianceField::Gradients::reset(const RadianceField& f) {
  grid.assign(f.grid().params().size(), 0.0f);
  density.assign(f.density_mlp().params().size(), 0.0f);
  colour.assign(f.colour_mlp().params().size(), 0.0f);
  touched.assign(f.grid().entries(), 0);
}

void RadianceField::forward(const float* x, const float* d, std::size_t n, float* sigma, float* rgb, Batch& b,
                            int threads) const {
  const int E = grid_.output_dims(), G = config_.geometry_features, C = G + kDirFeatures;
  const Eigen::Index rows = static_cast<Eigen::Index>(n);
  b.x.assign(x, x + 3 * n);
  b.enc.resize(rows, E);
  grid_.encode(x, n, b.enc.data(), threads);
  // The colour MLP's input rows: the density MLP's outputs (written there directly), then the
  // view direction's SH values.
  b.col_in.resize(rows, C);
  density_.forward(b.enc.data(), rows, b.col_in.data(), static_cast<std::size_t>(C), b.density_tape);
  // A ray's samples share its direction: its SH values are computed once per run of equal directions.
  float sh_f[kDirFeatures] = {};
  const float* last = nullptr;
  for (std::size_t i = 0; i < n; ++i) {
    const float* di = d + 3 * i;
    if (!last || di[0] != last[0] || di[1] != last[1] || di[2] != last[2]) {
      double sh[16];
      sh_basis(3, Eigen::Vector3d(di[0], di[1], di[2]), sh);
      for (int k = 0; k < kDirFeatures; ++k) sh_f[k] = static_cast<float>(sh[k]);
      last = di;
    }
    std::copy(sh_f, sh_f + kDirFeatures, b.col_in.data() + i * static_cast<std::size_t>(C) + G);
  }
  colour_.forward(b.col_in, b.col_out, b.colour_tape);
  for (std::size_t i = 0; i < n; ++i) {
    sigma[i] = trunc_exp(b.col_in(static_cast<Eigen::Index>(i), 0));
    for (int k = 0; k < 3; ++k) rgb[3 * i + k] = 1.0f / (1.0f + std::exp(-b.col_out(static_cast<Eigen::Index>(i), k)));
  }
}

void RadianceField::density(const float* x, std::size_t n, float* sigma, int threads) const {
  RowMatrixXf enc(static_cast<Eigen::Index>(n), grid_.output_dims()), geo;
  grid_.encode(x, n, enc.data(), threads);
  Mlp::Tape tape;
  density_.forward(enc, geo, tape);
  for (std::size_t i = 0; i < n; ++i) sigma[i] = trunc_exp(geo(static_cast<Eigen::Index>(i), 0));
}

void RadianceField::backward(const Batch& b, const float* d_sigma, const float* d_rgb, Gradients& g,
                             int threads) const {
  const Eigen::Index n = b.col_out.rows();
  const int G = config_.geometry_features;
  // Colour head: sigmoid' = s(1 − s).
  RowMatrixXf d_col(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const float s = 1.0f / (1.0f + std::exp(-b.col_out(i, k)));
      d_col(i, k) = d_rgb[3 * i + k] * s * (1 - s);
    }
  // Density head: the geometry features feed the colour MLP (only their gradient is needed of
  // its input); the first is also log density.
  RowMatrixXf d_geo;
  colour_.backward(b.colour_tape, d_col, g.colour.data(), &d_geo, G);
  for (Eigen::Index i = 0; i < n; ++i) d_geo(i, 0) += d_sigma[i] * trunc_exp_grad(b.col_in(i, 0));
  RowMatrixXf d_enc;
  density_.backward(b.density_tape, d_geo, g.density.data(), &d_enc);
  grid_.backward(b.x.data(), static_cast<std::size_t>(n), d_enc.data(), g.grid.data(),
                 g.touched.empty() ? nullptr : &g.touched, threads);
}

}  // namespace sd
