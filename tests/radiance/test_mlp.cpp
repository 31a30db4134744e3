// MLPs (no biases, ReLU hidden layers) against an independent double-precision evaluation and its
// finite differences; trunc_exp; Adam's update rule, sparse steps and L2.
#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/mlp.h>
#include <sd/splat/rasterizer.h>

#include <catch2/catch.hpp>
#include <cmath>

using namespace sd;

namespace {
// The same network evaluated in double from the weights alone (row-major layers, out × in).
std::vector<double> reference(const std::vector<int>& widths, const std::vector<double>& w,
                              const std::vector<double>& x) {
  std::vector<double> a = x;
  std::size_t off = 0;
  for (std::size_t k = 0; k + 1 < widths.size(); ++k) {
    std::vector<double> b(static_cast<std::size_t>(widths[k + 1]), 0.0);
    for (int o = 0; o < widths[k + 1]; ++o)
      for (int i = 0; i < widths[k]; ++i)
        b[static_cast<std::size_t>(o)] +=
            w[off + static_cast<std::size_t>(o * widths[k] + i)] * a[static_cast<std::size_t>(i)];
    off += static_cast<std::size_t>(widths[k] * widths[k + 1]);
    if (k + 2 < widths.size())
      for (double& v : b) v = std::max(v, 0.0);
    a = b;
  }
  return a;
}
}  // namespace

TEST_CASE("MLP forward and backward agree with an independent double evaluation", "[radiance][mlp]") {
  const std::vector<int> widths = {6, 9, 7, 4};
  Mlp net(widths, 3);
  Rng rng(4);
  const int n = 20;
  RowMatrixXf x(n, 6), r(n, 4);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  for (int i = 0; i < r.size(); ++i) r.data()[i] = static_cast<float>(rng.normal());
  RowMatrixXf out;
  Mlp::Tape tape;
  net.forward(x, out, tape);
  const std::vector<double> w(net.params().begin(), net.params().end());
  for (int i = 0; i < n; ++i) {
    const std::vector<double> xi(x.row(i).data(), x.row(i).data() + 6);
    const std::vector<double> ref = reference(widths, w, xi);
    for (int o = 0; o < 4; ++o) REQUIRE(out(i, o) == Approx(ref[static_cast<std::size_t>(o)]).margin(1e-5));
  }
  // loss = Σ r ⊙ out: compare the analytic gradients with central differences of the reference.
  std::vector<float> grad(net.params().size(), 0.0f);
  RowMatrixXf d_in;
  net.backward(tape, r, grad.data(), &d_in);
  auto loss = [&](const std::vector<double>& ww, int row, const std::vector<double>& xi) {
    const std::vector<double> o = reference(widths, ww, xi);
    double s = 0;
    for (int k = 0; k < 4; ++k) s += o[static_cast<std::size_t>(k)] * r(row, k);
    return s;
  };
  const double h = 1e-6;
  for (std::size_t j = 0; j < w.size(); j += 3) {
    double fd = 0;
    for (int i = 0; i < n; ++i) {
      const std::vector<double> xi(x.row(i).data(), x.row(i).data() + 6);
      std::vector<double> wp = w, wm = w;
      wp[j] += h, wm[j] -= h;
      fd += (loss(wp, i, xi) - loss(wm, i, xi)) / (2 * h);
    }
    REQUIRE(grad[j] == Approx(fd).epsilon(1e-4).margin(1e-4));
  }
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 6; ++a) {
      std::vector<double> xp(x.row(i).data(), x.row(i).data() + 6), xm = xp;
      xp[static_cast<std::size_t>(a)] += h, xm[static_cast<std::size_t>(a)] -= h;
      REQUIRE(d_in(i, a) == Approx((loss(w, i, xp) - loss(w, i, xm)) / (2 * h)).epsilon(1e-4).margin(1e-4));
    }
  CHECK_THROWS_AS(net.forward(RowMatrixXf(2, 5), out, tape), InvalidInput);
  CHECK_THROWS_AS(Mlp({4}, 1), InvalidInput);
}

TEST_CASE("MLP kernels: the field's widths, blocks of rows and tails, baseline, AVX2 and AVX-512 alike",
          "[radiance][mlp]") {
  // Widths that exercise full 64-column blocks, 16- and 8-column blocks, the scalar tails and the
  // narrow output (3), and row counts beyond one 2048-row block and not a multiple of four;
  // checked against double precision forward and backward (backpropagation written out here,
  // independently of the kernels).
  std::vector<MlpKernels> kinds = {MlpKernels::Baseline};
  if (simd_supported(SimdLevel::Avx2)) kinds.push_back(MlpKernels::Avx2);
  if (simd_supported(SimdLevel::Avx512)) kinds.push_back(MlpKernels::Avx512);
  const MlpKernels kind = GENERATE_COPY(from_range(kinds));
  const std::vector<int> widths = GENERATE(std::vector<int>{24, 64, 16}, std::vector<int>{32, 64, 64, 3},
                                           std::vector<int>{13, 40, 11}, std::vector<int>{57, 88, 7});
  INFO("kernels " << use_mlp_kernels(kind) << ", widths " << widths[0] << "-" << widths[1] << "-" << widths.back());
  Mlp net(widths, 11);
  Rng rng(12);
  const int n = 2101, in_w = widths.front(), out_w = widths.back();
  RowMatrixXf x(n, in_w), r(n, out_w);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  for (int i = 0; i < r.size(); ++i) r.data()[i] = static_cast<float>(rng.normal());
  RowMatrixXf out, d_in;
  Mlp::Tape tape;
  net.forward(x, out, tape);
  std::vector<float> grad(net.params().size(), 0.0f);
  net.backward(tape, r, grad.data(), &d_in);
  const std::vector<double> w(net.params().begin(), net.params().end());
  std::vector<double> g_ref(w.size(), 0.0);
  double worst_out = 0, worst_in = 0;
  for (int i = 0; i < n; ++i) {
    // Forward in double, keeping each layer's activations.
    std::vector<std::vector<double>> a{std::vector<double>(x.row(i).data(), x.row(i).data() + in_w)};
    std::size_t off = 0;
    std::vector<std::size_t> offs;
    for (std::size_t k = 0; k + 1 < widths.size(); ++k) {
      offs.push_back(off);
      std::vector<double> b(static_cast<std::size_t>(widths[k + 1]), 0.0);
      for (int o = 0; o < widths[k + 1]; ++o)
        for (int c = 0; c < widths[k]; ++c)
          b[static_cast<std::size_t>(o)] +=
              w[off + static_cast<std::size_t>(o * widths[k] + c)] * a.back()[static_cast<std::size_t>(c)];
      off += static_cast<std::size_t>(widths[k] * widths[k + 1]);
      if (k + 2 < widths.size())
        for (double& v : b) v = std::max(v, 0.0);
      a.push_back(b);
    }
    for (int o = 0; o < out_w; ++o)
      worst_out = std::max(worst_out, std::abs(out(i, o) - a.back()[static_cast<std::size_t>(o)]));
    // Backward: d = r, through each layer (ReLU' where the activation is positive).
    std::vector<double> d(r.row(i).data(), r.row(i).data() + out_w);
    for (std::size_t k = widths.size() - 1; k-- > 0;) {
      std::vector<double> prev(static_cast<std::size_t>(widths[k]), 0.0);
      for (int o = 0; o < widths[k + 1]; ++o)
        for (int c = 0; c < widths[k]; ++c) {
          const std::size_t wi = offs[k] + static_cast<std::size_t>(o * widths[k] + c);
          g_ref[wi] += d[static_cast<std::size_t>(o)] * a[k][static_cast<std::size_t>(c)];
          prev[static_cast<std::size_t>(c)] += d[static_cast<std::size_t>(o)] * w[wi];
        }
      if (k > 0)
        for (int c = 0; c < widths[k]; ++c)
          if (!(a[k][static_cast<std::size_t>(c)] > 0)) prev[static_cast<std::size_t>(c)] = 0;
      d = prev;
    }
    for (int c = 0; c < in_w; ++c) worst_in = std::max(worst_in, std::abs(d_in(i, c) - d[static_cast<std::size_t>(c)]));
  }
  double worst_g = 0, scale = 0;
  for (std::size_t j = 0; j < w.size(); ++j)
    worst_g = std::max(worst_g, std::abs(grad[j] - g_ref[j])), scale = std::max(scale, std::abs(g_ref[j]));
  CHECK(worst_out < 1e-4);
  CHECK(worst_in < 1e-4);
  CHECK(worst_g < 1e-5 * scale + 1e-4);
  CHECK(scale > 1);  // the gradients are not vacuously small
  use_mlp_kernels(MlpKernels::Auto);
}

TEST_CASE("MLP kernels: AVX2 and AVX-512 give the same results to the bit; strided output, partial input gradient",
          "[radiance][mlp]") {
  const std::vector<int> widths = {32, 64, 64, 3};
  Mlp net(widths, 21);
  Rng rng(22);
  const int n = 3001;
  RowMatrixXf x(n, 32), r(n, 3);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.normal());
  for (int i = 0; i < r.size(); ++i) r.data()[i] = static_cast<float>(rng.normal());
  struct Run {
    RowMatrixXf out, d_in, d_part, strided;
    std::vector<float> grad;
  };
  auto run = [&](MlpKernels kind) {
    use_mlp_kernels(kind);
    Run o;
    Mlp::Tape tape;
    net.forward(x, o.out, tape);
    o.grad.assign(net.params().size(), 0.0f);
    net.backward(tape, r, o.grad.data(), &o.d_in);
    std::vector<float> scratch(net.params().size(), 0.0f);
    net.backward(tape, r, scratch.data(), &o.d_part, 5);  // the first five input columns only
    o.strided = RowMatrixXf::Constant(n, 7, -9.0f);       // rows of 7: outputs in columns 0..2
    Mlp::Tape t2;
    net.forward(x.data(), n, o.strided.data(), 7, t2);
    return o;
  };
  const Run base = run(MlpKernels::Baseline);
  // Within the baseline: the partial input gradient is the full one's first columns, the strided
  // output the plain one, and the rest of each strided row is untouched.
  REQUIRE(base.d_part.cols() == 5);
  CHECK(base.d_part == base.d_in.leftCols(5));
  CHECK(base.strided.leftCols(3) == base.out);
  CHECK((base.strided.rightCols(4).array() == -9.0f).all());
  if (!simd_supported(SimdLevel::Avx512)) {
    use_mlp_kernels(MlpKernels::Auto);
    WARN("skipped: this CPU has no AVX-512");
    return;
  }
  const Run a2 = run(MlpKernels::Avx2), a5 = run(MlpKernels::Avx512);
  use_mlp_kernels(MlpKernels::Auto);
  CHECK(a2.out == a5.out);
  CHECK(a2.d_in == a5.d_in);
  CHECK(a2.grad == a5.grad);
  CHECK(a5.d_part == a5.d_in.leftCols(5));
  CHECK(a2.d_part == a2.d_in.leftCols(5));
  CHECK(a5.strided.leftCols(3) == a5.out);
  // and they are not the baseline's own numbers by accident (fused multiply-adds round differently)
  CHECK((a5.out - base.out).cwiseAbs().maxCoeff() > 0.0f);
  CHECK((a5.out - base.out).cwiseAbs().maxCoeff() < 1e-4f);
}

TEST_CASE("trunc_exp: exp forward, gradient clamped to exp(±15)", "[radiance][mlp]") {
  CHECK(trunc_exp(2.0f) == Approx(std::exp(2.0)));
  CHECK(trunc_exp_grad(2.0f) == Approx(std::exp(2.0)));
  CHECK(trunc_exp_grad(40.0f) == Approx(std::exp(15.0)));
  CHECK(trunc_exp_grad(-40.0f) == Approx(std::exp(-15.0)));
}

TEST_CASE("Adam: the update rule, sparse steps and L2", "[radiance][adam]") {
  // The first Adam step moves every parameter by lr against the sign of its gradient.
  std::vector<float> p = {1.0f, -2.0f, 0.5f}, g = {0.3f, -4.0f, 1e-3f};
  Adam a(3, {0.01f});
  a.step(p.data(), g.data());
  CHECK(p[0] == Approx(0.99f));
  CHECK(p[1] == Approx(-1.99f));
  CHECK(p[2] == Approx(0.49f));
  // Two steps by hand: m, v with bias correction.
  std::vector<float> q = {0.0f};
  Adam b(1, {0.1f});
  const float g1 = 2.0f, g2 = -1.0f;
  b.step(q.data(), &g1);
  b.step(q.data(), &g2);
  const double m = 0.1 * (0.9 * 2.0) + 0.1 * (-1.0), v = 0.01 * (0.99 * 4.0) + 0.01 * 1.0;  // (1−β)·… after two steps
  const double mh = m / (1 - 0.81), vh = v / (1 - 0.9801);
  CHECK(q[0] == Approx(-0.1 - 0.1 * mh / std::sqrt(vh)).epsilon(1e-5));
  CHECK(b.steps() == 2);
  // Sparse: a zero gradient leaves the parameter and its moments untouched.
  AdamOptions so;
  so.skip_zero_gradients = true;
  std::vector<float> s = {1.0f, 1.0f}, gs = {0.5f, 0.0f};
  Adam c(2, so);
  c.step(s.data(), gs.data());
  CHECK(s[1] == 1.0f);
  CHECK(c.first_moment()[1] == 0.0f);
  CHECK(s[0] < 1.0f);
  // L2 pulls towards zero with no data gradient; Adam converges on a quadratic.
  AdamOptions lo;
  lo.l2 = 1.0f;
  std::vector<float> z = {3.0f}, zero = {0.0f};
  Adam d(1, lo);
  for (int i = 0; i < 2000; ++i) d.step(z.data(), zero.data());
  CHECK(std::abs(z[0]) < 0.05);
  std::vector<float> x = {5.0f, -3.0f};
  Adam e(2, {0.05f});
  for (int i = 0; i < 3000; ++i) {
    const std::vector<float> gx = {2 * (x[0] - 1.0f), 2 * (x[1] + 2.0f)};
    e.step(x.data(), gx.data());
  }
  CHECK(x[0] == Approx(1.0f).margin(1e-2));
  CHECK(x[1] == Approx(-2.0f).margin(1e-2));
}
