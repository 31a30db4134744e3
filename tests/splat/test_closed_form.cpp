// The projection checked against closed forms and an independent double-precision EWA evaluation.
#include <sd/core/rng.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/sh.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>

#include "fixtures.h"

using namespace sd;

TEST_CASE("one isotropic Gaussian renders its closed-form image", "[splat][raster]") {
  const int W = 64, H = 48;
  const double f = 50, z = 3, sigma = 0.12, opacity = 0.8;
  Gaussians g;
  g.resize(1, 0);
  g.means.row(0) << 0, 0, static_cast<float>(z);
  g.log_scales.setConstant(static_cast<float>(std::log(sigma)));
  g.opacity_logits(0) = logit(static_cast<float>(opacity));
  const double colour[3] = {0.9, 0.4, 0.1};
  for (int c = 0; c < 3; ++c) g.sh(0, c) = static_cast<float>((colour[c] - 0.5) / 0.28209479177387814);
  const float bg[3] = {0.1f, 0.2f, 0.3f};
  RasterOptions ro;
  ro.background = {bg[0], bg[1], bg[2]};
  const RenderResult r = render(g, test::front_camera(W, H, f), ro);
  // Centre at ((W−1)/2, (H−1)/2); screen variance (fσ/z)² + 0.3; α = min(0.99, o·exp(−d²/2s²)).
  const double s2 = std::pow(f * sigma / z, 2) + 0.3;
  const double radius = std::ceil(3 * std::sqrt(s2 + std::sqrt(0.1)));  // λ = mid + sqrt(max(0.1, 0))
  int checked = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double dx = x - (W - 1) / 2.0, dy = y - (H - 1) / 2.0;
      double a = std::min(0.99, opacity * std::exp(-0.5 * (dx * dx + dy * dy) / s2));
      if (std::abs(a - 1.0 / 255) < 1e-5) continue;  // on the cut-off: either answer is right
      if (a < 1.0 / 255) a = 0;
      // Tiles outside the 3σ-radius rectangle never see the Gaussian.
      const double cxp = (W - 1) / 2.0, cyp = (H - 1) / 2.0;
      const int tx = x / 16, ty = y / 16;
      if (tx < int((cxp - radius) / 16) || tx >= int((cxp + radius + 15) / 16) || ty < int((cyp - radius) / 16) ||
          ty >= int((cyp + radius + 15) / 16))
        a = 0;
      for (int c = 0; c < 3; ++c)
        CHECK(r.rgb[3 * (y * W + x) + c] == Approx(colour[c] * a + bg[c] * (1 - a)).margin(2e-6));
      CHECK(r.alpha[y * W + x] == Approx(a).margin(2e-6));
      if (a > 0) CHECK(r.depth[y * W + x] == Approx(z).epsilon(1e-5));  // Σ zαT / (1 − T) in float
      ++checked;
    }
  CHECK(checked > W * H - 20);
  CHECK(r.contributors[(H / 2) * W + W / 2] == 1);
}

TEST_CASE("anisotropic off-axis Gaussians match an independent double-precision EWA", "[splat][raster]") {
  Rng rng(21);
  const int W = 96, H = 72;
  Camera cam = test::front_camera(W, H, 80);
  // A general camera pose.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  cam.R = R;
  cam.t = Eigen::Vector3d(0.1, -0.2, 0.3);
  for (int trial = 0; trial < 30; ++trial) {
    Gaussians g;
    g.resize(1, 1);
    const Eigen::Vector3d pc(rng.uniform(-0.8, 0.8), rng.uniform(-0.6, 0.6), rng.uniform(2, 5));  // camera frame
    const Eigen::Vector3d pw = R.transpose() * (pc - cam.t);
    g.means.row(0) = pw.cast<float>().transpose();
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized();
    g.rotations.row(0) << float(q.w()), float(q.x()), float(q.y()), float(q.z());
    const Eigen::Vector3d s(std::exp(rng.uniform(-3, -1.5)), std::exp(rng.uniform(-3, -1.5)),
                            std::exp(rng.uniform(-3, -1.5)));
    g.log_scales.row(0) = s.array().log().cast<float>().matrix().transpose();
    const double op = rng.uniform(0.3, 0.95);
    g.opacity_logits(0) = logit(float(op));
    for (int k = 0; k < 12; ++k) g.sh(0, k) = float(0.4 * rng.normal());
    const RenderResult r = render(g, cam);

    // Independent evaluation in double: Σ = R S² Rᵀ, J at the (unclamped: the point is on screen) mean.
    const Eigen::Matrix3d Rq = q.toRotationMatrix();
    const Eigen::Matrix3d S3 = Rq * s.cwiseAbs2().asDiagonal() * Rq.transpose();
    Eigen::Matrix<double, 2, 3> J;
    J << cam.fx / pc.z(), 0, -cam.fx * pc.x() / (pc.z() * pc.z()), 0, cam.fy / pc.z(),
        -cam.fy * pc.y() / (pc.z() * pc.z());
    Eigen::Matrix2d S2 = J * R * S3 * R.transpose() * J.transpose();
    S2(0, 0) += 0.3;
    S2(1, 1) += 0.3;
    const Eigen::Matrix2d C = S2.inverse();
    const Eigen::Vector2d m(cam.fx * pc.x() / pc.z() + cam.cx - 0.5, cam.fy * pc.y() / pc.z() + cam.cy - 0.5);
    Eigen::Vector3d dir = (pw - cam.centre()).normalized();
    double colour[3];
    for (int c = 0; c < 3; ++c) {
      const double v = 0.5 + 0.28209479177387814 * g.sh(0, c) - 0.4886025119029199 * dir.y() * g.sh(0, 3 + c) +
                       0.4886025119029199 * dir.z() * g.sh(0, 6 + c) - 0.4886025119029199 * dir.x() * g.sh(0, 9 + c);
      colour[c] = std::max(v, 0.0);
    }
    const double mid = 0.5 * (S2(0, 0) + S2(1, 1)), det = S2.determinant();
    const double radius = std::ceil(3 * std::sqrt(mid + std::sqrt(std::max(0.1, mid * mid - det))));
    int compared = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const Eigen::Vector2d d = m - Eigen::Vector2d(x, y);
        double a = std::min(0.99, op * std::exp(-0.5 * d.dot(C * d)));
        if (std::abs(a - 1.0 / 255) < 2e-4) continue;  // float vs double on the cut-off
        const int tx = x / 16, ty = y / 16;
        const bool in_rect = tx >= std::max(0, int((m.x() - radius) / 16)) && tx < int((m.x() + radius + 15) / 16) &&
                             ty >= std::max(0, int((m.y() - radius) / 16)) && ty < int((m.y() + radius + 15) / 16);
        if (std::abs(std::fmod(m.x() - radius, 16.0)) < 1e-3 || std::abs(std::fmod(m.y() - radius, 16.0)) < 1e-3)
          continue;
        if (a < 1.0 / 255 || !in_rect) a = 0;
        for (int c = 0; c < 3; ++c) CHECK(r.rgb[3 * (y * W + x) + c] == Approx(colour[c] * a).margin(1e-4));
        ++compared;
      }
    CHECK(compared > W * H - 200);
  }
}
