// The differentiable silhouette: its alpha is render()'s, and its backward pass is the derivative
// of that alpha — checked against central differences of an independent double-precision
// reference of [3dgs-raster] written from the formulas (Σ taken as given, so the covariance
// gradient is checked entry by entry), and against central differences of the real renderer.
#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/silhouette.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <optional>
#include <vector>

#include "fixtures.h"

using namespace sd;

namespace {

// Σ of Gaussian i from its quaternion and scales.
Eigen::Matrix3d sigma_of(const Gaussians& g, Eigen::Index i) {
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  const Eigen::Vector3d s = g.log_scales.row(i).transpose().cast<double>().array().exp();
  const Eigen::Matrix3d M = q.toRotationMatrix() * s.asDiagonal();
  return M * M.transpose();
}

// Σ_p w_p α_p in double precision, straight from [3dgs-raster]: per Gaussian the view position,
// the clamped EWA Jacobian, Σ₂ + 0.3, conic, 3σ radius and tile rectangle, the opacity (with the
// antialiasing factor); per pixel front to back with the cut-offs. Means and covariances given.
double weighted_alpha(const Gaussians& g, const std::vector<Eigen::Vector3d>& mu, const std::vector<Eigen::Matrix3d>& S,
                      const Camera& cam, bool aa, const std::vector<double>& w) {
  struct P2 {
    double mx, my, ca, cb, cc, o, z;
    int x0, y0, x1, y1;
    std::size_t i;
  };
  std::vector<P2> vis;
  const int tiles_x = (cam.width + 15) / 16, tiles_y = (cam.height + 15) / 16;
  for (std::size_t i = 0; i < mu.size(); ++i) {
    const Eigen::Vector3d v = cam.R * mu[i] + cam.t;
    if (!(v.z() > 0.2)) continue;
    const double lxp = 1.3 * (cam.width - cam.cx) / cam.fx, lxn = 1.3 * cam.cx / cam.fx;
    const double lyp = 1.3 * (cam.height - cam.cy) / cam.fy, lyn = 1.3 * cam.cy / cam.fy;
    const double tx = std::clamp(v.x() / v.z(), -lxn, lxp) * v.z(), ty = std::clamp(v.y() / v.z(), -lyn, lyp) * v.z();
    Eigen::Matrix<double, 2, 3> J;
    J << cam.fx / v.z(), 0, -cam.fx * tx / (v.z() * v.z()), 0, cam.fy / v.z(), -cam.fy * ty / (v.z() * v.z());
    const Eigen::Matrix<double, 2, 3> T = J * cam.R;
    Eigen::Matrix2d s2 = T * S[i] * T.transpose();
    const double det0 = s2.determinant();
    s2(0, 0) += 0.3, s2(1, 1) += 0.3;
    const double det = s2.determinant();
    double o = 1 / (1 + std::exp(-double(g.opacity_logits(static_cast<Eigen::Index>(i)))));
    if (aa) o *= std::sqrt(std::max(0.000025, det0 / det));
    if (!(o >= 1.0 / 255)) continue;
    const Eigen::Matrix2d C = s2.inverse();
    const double mid = 0.5 * (s2(0, 0) + s2(1, 1));
    const double radius = std::ceil(3 * std::sqrt(mid + std::sqrt(std::max(0.1, mid * mid - det))));
    const double mx = cam.fx * v.x() / v.z() + cam.cx - 0.5, my = cam.fy * v.y() / v.z() + cam.cy - 0.5;
    const int x0 = std::min(tiles_x, std::max(0, int((mx - radius) / 16))),
              y0 = std::min(tiles_y, std::max(0, int((my - radius) / 16)));
    const int x1 = std::min(tiles_x, std::max(0, int((mx + radius + 15) / 16))),
              y1 = std::min(tiles_y, std::max(0, int((my + radius + 15) / 16)));
    if ((x1 - x0) * (y1 - y0) == 0) continue;
    vis.push_back({mx, my, C(0, 0), C(0, 1), C(1, 1), o, v.z(), x0, y0, x1, y1, i});
  }
  std::stable_sort(vis.begin(), vis.end(), [](const P2& a, const P2& b) { return a.z < b.z; });
  double total = 0;
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      const double wp = w[static_cast<std::size_t>(py) * cam.width + px];
      if (wp == 0) continue;
      double T = 1;
      for (const P2& q : vis) {
        if (px / 16 < q.x0 || px / 16 >= q.x1 || py / 16 < q.y0 || py / 16 >= q.y1) continue;
        const double dx = q.mx - px, dy = q.my - py;
        const double power = -0.5 * (q.ca * dx * dx + q.cc * dy * dy) - q.cb * dx * dy;
        if (power > 0) continue;
        const double a = std::min(0.99, q.o * std::exp(power));
        if (a < 1.0 / 255) continue;
        if (T * (1 - a) < 0.0001) break;
        T *= 1 - a;
      }
      total += wp * (1 - T);
    }
  return total;
}

struct Scene {
  Gaussians g;
  Camera cam;
  std::vector<double> w;
  std::vector<float> wf;
  // `smooth`: large Gaussians and smoothly varying weights (few pixels at the cut-offs);
  // otherwise small ones and random weights of both signs.
  explicit Scene(std::uint64_t seed, int count = 60, bool smooth = false) {
    test::RandomSceneOptions o;
    o.count = count;
    o.sh_degree = 0;
    o.spread = smooth ? 0.4 : 0.6;
    o.log_scale_mean = smooth ? -1.3 : -2.2;
    o.log_scale_sd = smooth ? 0.2 : 0.6;
    o.seed = seed;
    g = test::random_scene(o);
    cam = test::front_camera(40, 36, 36);
    Rng rng(seed + 100);
    for (int p = 0; p < cam.width * cam.height; ++p) {
      const int px = p % cam.width, py = p / cam.width;
      wf.push_back(
          static_cast<float>(smooth ? 0.6 + 0.4 * std::sin(px / 5.0) * std::cos(py / 7.0) : rng.uniform(-1, 1)));
      w.push_back(wf.back());
    }
  }
};

// render()'s alpha is only piecewise smooth: a Gaussian crossing α = 1/255 at a pixel, or its tile
// rectangle gaining a row of tiles, makes it jump, which central differences see and the
// derivative does not. Four broad Gaussians (σ about the image's size, α ≥ 1/255 over all of it,
// their rectangles the whole image, α below 0.99, T above 1e-4) have no such event nearby: there
// the float renderer's central differences are the derivative.
// Σ_p w_p α_p of render()'s alpha of g, seen by the scene's camera.
double weighted_render(const Scene& s, const Gaussians& g, const RasterOptions& o) {
  const RenderResult r = render(g, s.cam, o);
  double l = 0;
  for (std::size_t p = 0; p < r.alpha.size(); ++p) l += s.w[p] * r.alpha[p];
  return l;
}

Scene broad_scene() {
  Scene s(11, 4, true);
  Rng rg(8);
  for (Eigen::Index i = 0; i < s.g.size(); ++i) {
    s.g.means.row(i) << static_cast<float>(rg.uniform(-0.3, 0.3)), static_cast<float>(rg.uniform(-0.3, 0.3)),
        static_cast<float>(rg.uniform(3.5, 4.5));
    for (int k = 0; k < 3; ++k) s.g.log_scales(i, k) = static_cast<float>(rg.uniform(1.0, 1.3));
    s.g.opacity_logits(i) = static_cast<float>(rg.uniform(-1.0, 0.5));
  }
  return s;
}

}  // namespace

TEST_CASE("silhouette: alpha is the rasterizer's", "[splat][silhouette]") {
  for (bool aa : {false, true}) {
    const Scene s(3, 400);
    RasterOptions o;
    o.antialiased = aa;
    SilhouetteRasterizer sr;
    std::vector<float> alpha, alpha2;
    sr.alpha(s.g, s.cam, o, alpha);
    for (SimdLevel simd : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
      if (!simd_supported(simd)) continue;
      o.simd = simd;
      const RenderResult r = render(s.g, s.cam, o);
      REQUIRE(alpha.size() == r.alpha.size());
      CHECK(alpha == r.alpha);  // (the scalar replay rounds as every tile kernel does)
    }
    int covered = 0;
    for (float a : alpha) covered += a > 0.5f;
    CHECK(covered > 100);
    SilhouetteGradients grads;
    sr.backward(s.g, s.cam, o, s.wf, grads, &alpha2);
    CHECK(alpha2 == alpha);  // the backward pass's forward is the same
  }
}

TEST_CASE("silhouette: the backward pass is the derivative of the reference alpha (means and covariances)",
          "[splat][silhouette]") {
  for (bool aa : {false, true}) {
    INFO((aa ? "antialiased" : "plain"));
    const Scene s(aa ? 7 : 5);
    RasterOptions o;
    o.antialiased = aa;
    o.threads = 2;
    SilhouetteRasterizer sr;
    SilhouetteGradients gr;
    sr.backward(s.g, s.cam, o, s.wf, gr);
    std::vector<Eigen::Vector3d> mu(static_cast<std::size_t>(s.g.size()));
    std::vector<Eigen::Matrix3d> S(mu.size());
    for (Eigen::Index i = 0; i < s.g.size(); ++i) {
      mu[static_cast<std::size_t>(i)] = s.g.means.row(i).transpose().cast<double>();
      S[static_cast<std::size_t>(i)] = sigma_of(s.g, i);
    }
    const double base = weighted_alpha(s.g, mu, S, s.cam, aa, s.w);
    double worst = 0, scale = 0;
    int checked = 0;
    const int kk[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
    for (std::size_t i = 0; i < mu.size(); ++i) {
      if (gr.mean.row(static_cast<Eigen::Index>(i)).isZero(0)) continue;
      for (int k = 0; k < 9; ++k) {
        // The step: small next to a pixel (means) or to the smallest axis variance (covariances).
        const double h = k < 3 ? 1e-6 : 1e-6 * S[i].diagonal().minCoeff();
        auto at = [&](double sign) {
          std::vector<Eigen::Vector3d> m2 = mu;
          std::vector<Eigen::Matrix3d> S2 = S;
          if (k < 3)
            m2[i](k) += sign * h;
          else {
            const int a = kk[k - 3][0], b = kk[k - 3][1];
            S2[i](a, b) += sign * h;
            if (a != b) S2[i](b, a) += sign * h;
          }
          return weighted_alpha(s.g, m2, S2, s.cam, aa, s.w);
        };
        const double fd = (at(1) - at(-1)) / (2 * h);
        const double an =
            k < 3 ? gr.mean(static_cast<Eigen::Index>(i), k) : gr.cov(static_cast<Eigen::Index>(i), k - 3);
        worst = std::max(worst, std::abs(fd - an));
        scale = std::max(scale, std::abs(fd));
        ++checked;
      }
    }
    INFO("weighted alpha " << base << ", " << checked << " derivatives, largest " << scale << ", worst difference "
                           << worst);
    CHECK(checked > 200);
    CHECK(worst <= 1e-4 * scale);
  }
}

TEST_CASE("silhouette: the backward pass is the derivative of the real renderer's alpha", "[splat][silhouette]") {
  const Scene s = broad_scene();
  RasterOptions o;
  SilhouetteRasterizer sr;
  SilhouetteGradients gr;
  sr.backward(s.g, s.cam, o, s.wf, gr);
  // Moving every mean along one random direction: the directional derivative, by central
  // differences of render()'s float alpha, with a step large next to its rounding.
  Rng rng(4);
  Eigen::MatrixX3f dir(s.g.size(), 3);
  for (Eigen::Index i = 0; i < dir.rows(); ++i)
    for (int k = 0; k < 3; ++k) dir(i, k) = static_cast<float>(rng.uniform(-1, 1));
  const double h = 1e-2;
  auto loss = [&](double t) {
    Gaussians g = s.g;
    g.means += (t * dir.cast<double>()).cast<float>();
    return weighted_render(s, g, o);
  };
  const double fd = (loss(h) - loss(-h)) / (2 * h);
  const double an = (gr.mean.array() * dir.cast<double>().array()).sum();
  INFO("directional derivative: analytic " << an << ", central differences " << fd);
  CHECK(std::abs(fd - an) <= 1e-3 * std::abs(an));
  // The same through the scales (covariances): d/dt of log-scales, chained by hand,
  // ∂Σ/∂log s_k = 2 s_k² r_k r_kᵀ (r_k the rotation's column k).
  Eigen::MatrixX3f ds(s.g.size(), 3);
  for (Eigen::Index i = 0; i < ds.rows(); ++i)
    for (int k = 0; k < 3; ++k) ds(i, k) = static_cast<float>(rng.uniform(-1, 1));
  auto loss_s = [&](double t) {
    Gaussians g = s.g;
    g.log_scales += (t * ds.cast<double>()).cast<float>();
    return weighted_render(s, g, o);
  };
  double an_s = 0;
  for (Eigen::Index i = 0; i < s.g.size(); ++i) {
    Eigen::Quaterniond q(s.g.rotations(i, 0), s.g.rotations(i, 1), s.g.rotations(i, 2), s.g.rotations(i, 3));
    const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
    Eigen::Matrix3d dS = Eigen::Matrix3d::Zero();
    for (int k = 0; k < 3; ++k)
      dS += ds(i, k) * 2 * std::exp(2.0 * s.g.log_scales(i, k)) * R.col(k) * R.col(k).transpose();
    const double e[6] = {dS(0, 0), dS(0, 1), dS(0, 2), dS(1, 1), dS(1, 2), dS(2, 2)};
    for (int k = 0; k < 6; ++k) an_s += gr.cov(i, k) * e[k];
  }
  const double fd_s = (loss_s(h) - loss_s(-h)) / (2 * h);
  INFO("through the scales: analytic " << an_s << ", central differences " << fd_s);
  CHECK(std::abs(fd_s - an_s) <= 1e-3 * std::abs(an_s));
}

TEST_CASE("silhouette: the backward pass gives the same gradients on any number of threads", "[splat][silhouette]") {
  const Scene s(13, 300);
  SilhouetteRasterizer sr;
  SilhouetteGradients a, b;
  RasterOptions o;
  o.threads = 1;
  sr.backward(s.g, s.cam, o, s.wf, a);
  o.threads = 2;
  SilhouetteRasterizer sr2;
  sr2.backward(s.g, s.cam, o, s.wf, b);
  CHECK(a.mean == b.mean);
  CHECK(a.cov == b.cov);
  CHECK(a.mean.cwiseAbs().maxCoeff() > 0);
  // Every instruction set's kernel: the same blends and per-blend terms, summed over lanes of
  // another width, and the same alpha as render().
  std::vector<float> alpha;
  for (SimdLevel simd : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
    if (!simd_supported(simd)) continue;
    o.simd = simd;
    SilhouetteRasterizer sr3;
    SilhouetteGradients c;
    sr3.backward(s.g, s.cam, o, s.wf, c, &alpha);
    INFO("simd " << int(simd));
    CHECK((c.mean - a.mean).cwiseAbs().maxCoeff() <= 1e-12 * a.mean.cwiseAbs().maxCoeff());
    CHECK((c.cov - a.cov).cwiseAbs().maxCoeff() <= 1e-12 * a.cov.cwiseAbs().maxCoeff());
    CHECK(alpha == render(s.g, s.cam, o).alpha);
  }
  // The per-pixel rows replayed by every kernel: the same blends, so the same rows to the bit,
  // and render()'s alpha.
  std::vector<std::uint32_t> every(static_cast<std::size_t>(s.cam.width * s.cam.height));
  for (std::size_t p = 0; p < every.size(); ++p) every[p] = static_cast<std::uint32_t>(p);
  std::optional<PixelJacobians> first;
  for (SimdLevel simd : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
    if (!simd_supported(simd)) continue;
    o.simd = simd;
    INFO("simd " << int(simd));
    SilhouetteRasterizer sr4;
    PixelJacobians pj;
    sr4.pixel_jacobians(s.g, s.cam, o, every, pj);
    CHECK(pj.alpha == render(s.g, s.cam, o).alpha);
    CHECK(pj.gaussian.size() > 1000);
    if (!first) {
      first = pj;
      continue;
    }
    CHECK(pj.start == first->start);
    CHECK(pj.gaussian == first->gaussian);
    CHECK(pj.d == first->d);
  }
}

TEST_CASE("silhouette: chained through a cage, the gradient is the derivative with respect to the cage's vertices",
          "[splat][silhouette][cage]") {
  // The event-free broad Gaussians, inside a box cage; the target is the box with every vertex
  // moved a little. L(target) = Σ_p w_p α_p of render(deform(rest, target)).
  const Scene s = broad_scene();
  Rng rg(8);
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  Mesh target = cage;
  for (Eigen::Index v = 0; v < target.V.rows(); ++v)
    for (int k = 0; k < 3; ++k) target.V(v, k) += 0.1 * rg.uniform(-1, 1);
  CageDeformer d(cage);
  d.bind(s.g);
  RasterOptions o;
  auto loss = [&](const Mesh& t, SilhouetteGradients* grads) {
    Gaussians g = s.g;
    d.deform(t, g);
    SilhouetteRasterizer sr;
    std::vector<float> alpha;
    if (grads)
      sr.backward(g, s.cam, o, s.wf, *grads, &alpha);
    else
      sr.alpha(g, s.cam, o, alpha);
    double l = 0;
    for (std::size_t p = 0; p < alpha.size(); ++p) l += s.w[p] * alpha[p];
    return l;
  };
  SilhouetteGradients grads;
  loss(target, &grads);
  const Eigen::MatrixX3d gv = d.vertex_gradient(s.g, target, grads);
  Eigen::MatrixX3d dir(target.V.rows(), 3);
  for (Eigen::Index v = 0; v < dir.rows(); ++v)
    for (int k = 0; k < 3; ++k) dir(v, k) = rg.uniform(-1, 1);
  const double h = 1e-2;
  Mesh plus = target, minus = target;
  plus.V += h * dir, minus.V -= h * dir;
  const double fd = (loss(plus, nullptr) - loss(minus, nullptr)) / (2 * h);
  const double an = (gv.array() * dir.array()).sum();
  INFO("analytic " << an << ", central differences " << fd);
  CHECK(std::abs(fd - an) <= 2e-3 * std::abs(an));
  CHECK(std::abs(an) > 0.1);
  // A vertex at a time (the box's corners pull on everything: mean value coordinates are global).
  for (Eigen::Index v : {Eigen::Index(0), Eigen::Index(5)})
    for (int k = 0; k < 3; ++k) {
      Mesh p = target, m = target;
      p.V(v, k) += h, m.V(v, k) -= h;
      const double fdv = (loss(p, nullptr) - loss(m, nullptr)) / (2 * h);
      INFO("vertex " << v << " axis " << k << ": analytic " << gv(v, k) << ", central differences " << fdv);
      CHECK(std::abs(fdv - gv(v, k)) <= 2e-3 * gv.cwiseAbs().maxCoeff());
    }
  // The rest state through an identity target: the same formula with J = I.
  CHECK_NOTHROW(d.vertex_gradient(s.g, cage, grads));
  CHECK_THROWS_AS(d.vertex_gradient(s.g, cage, SilhouetteGradients{}), InvalidInput);
}

TEST_CASE("silhouette: per-pixel Jacobian rows agree with the backward pass, through the cage too",
          "[splat][silhouette][cage]") {
  Scene s(21, 150);  // small Gaussians, random weights of both signs
  for (Eigen::Index i = 0; i < s.g.size(); i += 7) s.g.opacity_logits(i) = 6.0f;  // some past the 0.99 clamp
  const Mesh cage = box_mesh(Eigen::Vector3d(-7, -7, 1.5), Eigen::Vector3d(7, 7, 9));
  Rng rg(5);
  Mesh target = cage;
  for (Eigen::Index v = 0; v < target.V.rows(); ++v)
    for (int k = 0; k < 3; ++k) target.V(v, k) += 0.3 * rg.uniform(-1, 1);
  CageDeformer d(cage);
  d.bind(s.g);
  Gaussians deformed = s.g;
  d.deform(target, deformed);
  RasterOptions o;
  SilhouetteRasterizer sr;
  std::vector<std::uint32_t> all(static_cast<std::size_t>(s.cam.width * s.cam.height));
  for (std::size_t p = 0; p < all.size(); ++p) all[p] = static_cast<std::uint32_t>(p);
  PixelJacobians pj;
  sr.pixel_jacobians(deformed, s.cam, o, all, pj);
  std::vector<float> alpha;
  SilhouetteGradients grads;
  sr.backward(deformed, s.cam, o, s.wf, grads, &alpha);
  CHECK(pj.alpha == alpha);
  REQUIRE(pj.start.size() == all.size() + 1);
  CHECK(pj.gaussian.size() > 1000);
  // Σ_p w_p (row p chained to the means) = the backward pass's mean gradient.
  Eigen::MatrixX3d from_rows = Eigen::MatrixX3d::Zero(s.g.size(), 3);
  for (std::size_t p = 0; p < all.size(); ++p)
    for (std::size_t e = pj.start[p]; e < pj.start[p + 1]; ++e) {
      const Eigen::Matrix<double, 1, 9> g9 = s.w[p] * Eigen::Map<const Eigen::Matrix<double, 1, 6>>(pj.d[e].data()) *
                                             projection_jacobian(deformed, pj.gaussian[e], s.cam, o);
      from_rows.row(pj.gaussian[e]) += g9.leftCols(3);
    }
  CHECK((from_rows - grads.mean).cwiseAbs().maxCoeff() <= 1e-9 * grads.mean.cwiseAbs().maxCoeff());
  // Through the cage: wᵀ (vertex Jacobian) = the vertex gradient.
  const Eigen::MatrixXd Jv = d.vertex_jacobian(s.g, target, deformed, s.cam, o, pj);
  REQUIRE(Jv.rows() == static_cast<Eigen::Index>(all.size()));
  REQUIRE(Jv.cols() == 3 * cage.V.rows());
  const Eigen::VectorXd w = Eigen::Map<const Eigen::VectorXd>(s.w.data(), static_cast<Eigen::Index>(s.w.size()));
  const Eigen::RowVectorXd wJ = w.transpose() * Jv;
  const Eigen::MatrixX3d gv = d.vertex_gradient(s.g, target, grads);
  double worst = 0;
  for (Eigen::Index j = 0; j < gv.rows(); ++j)
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(wJ(3 * j + k) - gv(j, k)));
  INFO("largest vertex gradient " << gv.cwiseAbs().maxCoeff() << ", worst difference " << worst);
  CHECK(worst <= 1e-9 * gv.cwiseAbs().maxCoeff());
  CHECK(gv.cwiseAbs().maxCoeff() > 0);
  // deform with J Σ (one pass over the binding): the same scene, jacobian_times_covariance's
  // products where the cage moves a Gaussian (Σ where it stays), and so the same rows.
  Gaussians again = s.g;
  std::vector<Eigen::Matrix3d> js;
  d.deform(target, again, js);
  CHECK(again.means == deformed.means);
  CHECK(again.rotations == deformed.rotations);
  CHECK(again.log_scales == deformed.log_scales);
  const std::vector<Eigen::Matrix3d> jt = d.jacobian_times_covariance(s.g, target);
  REQUIRE(js.size() == jt.size());
  int moved = 0;
  for (Eigen::Index i = 0; i < s.g.size(); ++i) {
    const Eigen::Matrix3d& a = js[static_cast<std::size_t>(i)];
    if (d.binding()->inside(i) >= 0.5f) {
      ++moved;
      CHECK((a - jt[static_cast<std::size_t>(i)]).cwiseAbs().maxCoeff() <=
            1e-12 * jt[static_cast<std::size_t>(i)].cwiseAbs().maxCoeff());
    } else {
      CHECK(a == covariance(s.g, i).cast<double>());
    }
  }
  CHECK(moved > 100);
  const Eigen::MatrixXd Jd = d.vertex_jacobian(s.g, target, again, s.cam, o, pj, js);
  CHECK((Jd - Jv).cwiseAbs().maxCoeff() <= 1e-12 * Jv.cwiseAbs().maxCoeff());
  // A few pixels, one of them twice: the same rows as in the full request.
  const std::vector<std::uint32_t> some = {5, 700, 700, 1439};
  PixelJacobians few;
  sr.pixel_jacobians(deformed, s.cam, o, some, few);
  for (std::size_t k = 0; k < some.size(); ++k) {
    REQUIRE(few.start[k + 1] - few.start[k] == pj.start[some[k] + 1] - pj.start[some[k]]);
    for (std::size_t e = 0; e < few.start[k + 1] - few.start[k]; ++e) {
      CHECK(few.gaussian[few.start[k] + e] == pj.gaussian[pj.start[some[k]] + e]);
      CHECK(few.d[few.start[k] + e] == pj.d[pj.start[some[k]] + e]);
    }
  }
  CHECK_THROWS_AS(sr.pixel_jacobians(deformed, s.cam, o, {static_cast<std::uint32_t>(all.size())}, few), InvalidInput);
  // With a weight cut-off: each row keeps, in order and unchanged, exactly the entries of weight
  // T_p·a/(1 − a) at or above it. That weight is ∂α_p/∂o · o, i.e. d[5]·o (blend_partials).
  const double cut = 2e-3;
  PixelJacobians cutp;
  sr.pixel_jacobians(deformed, s.cam, o, all, cutp, cut);
  CHECK(cutp.alpha == pj.alpha);
  std::size_t kept = 0, dropped = 0, near_cut = 0;
  for (std::size_t p = 0; p < all.size(); ++p) {
    std::size_t c = cutp.start[p];
    for (std::size_t e = pj.start[p]; e < pj.start[p + 1]; ++e) {
      const float op = 1.0f / (1.0f + std::exp(-deformed.opacity_logits(pj.gaussian[e])));
      const double weight = pj.d[e][5] * op;
      if (std::abs(weight - cut) < 1e-6 * cut) {  // too close to call at float opacity
        ++near_cut;
        if (c < cutp.start[p + 1] && cutp.gaussian[c] == pj.gaussian[e] && cutp.d[c] == pj.d[e]) ++c;
        continue;
      }
      if (weight >= cut) {
        REQUIRE(c < cutp.start[p + 1]);
        CHECK(cutp.gaussian[c] == pj.gaussian[e]);
        CHECK(cutp.d[c] == pj.d[e]);
        ++c, ++kept;
      } else {
        ++dropped;
      }
    }
    CHECK(c == cutp.start[p + 1]);
  }
  INFO("kept " << kept << ", dropped " << dropped << ", at the cut " << near_cut);
  CHECK(kept > 500);
  CHECK(dropped > 100);
  CHECK(near_cut < 5);
}
