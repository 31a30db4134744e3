// Gaussian transport by a local affine map: covariance J Σ Jᵀ, and SH rotation by polar(J).
#include <sd/core/rng.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/sh.h>
#include <sd/splat/transport.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "fixtures.h"

using namespace sd;

namespace {
Eigen::Matrix3d random_rotation(Rng& rng) {
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  return q.normalized().toRotationMatrix();
}
double sh_value(int degree, const float* coeffs, int channel, const Eigen::Vector3d& d) {
  double b[16];
  sh_basis(degree, d, b);
  double r = 0;
  for (int k = 0; k < (degree + 1) * (degree + 1); ++k) r += b[k] * coeffs[3 * k + channel];
  return r;
}
}  // namespace

TEST_CASE("sh_basis matches the rasterizer's SH evaluation", "[splat][transport]") {
  Rng rng(1);
  const Gaussians g = test::random_gaussians(20, 3, rng);
  for (int i = 0; i < 20; ++i) {
    Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    d.normalize();
    const auto c =
        eval_sh_color(3, &g.sh(i, 0), static_cast<float>(d.x()), static_cast<float>(d.y()), static_cast<float>(d.z()));
    for (int ch = 0; ch < 3; ++ch)
      CHECK(std::max(0.0, sh_value(3, &g.sh(i, 0), ch, d) + 0.5) == Approx(c[ch]).margin(1e-5));
  }
}

TEST_CASE("rotated SH coefficients show the old colour from the rotated direction", "[splat][transport]") {
  Rng rng(2);
  Gaussians g = test::random_gaussians(30, 3, rng);
  const Gaussians before = g;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Matrix3d R = random_rotation(rng);
    rotate_sh(&g.sh(i, 0), 3, sh_rotation(R));
    CHECK(g.sh(i, 0) == before.sh(i, 0));  // DC untouched
    for (int t = 0; t < 10; ++t) {
      Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      d.normalize();
      for (int ch = 0; ch < 3; ++ch)
        CHECK(sh_value(3, &g.sh(i, 0), ch, R * d) == Approx(sh_value(3, &before.sh(i, 0), ch, d)).margin(1e-5));
    }
  }
  // Identity leaves the coefficients as they were; two rotations compose.
  const ShRotation id = sh_rotation(Eigen::Matrix3d::Identity());
  CHECK((id.band3 - Eigen::Matrix<double, 7, 7>::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  const Eigen::Matrix3d A = random_rotation(rng), B = random_rotation(rng);
  CHECK((sh_rotation(A * B).band2 - sh_rotation(A).band2 * sh_rotation(B).band2).cwiseAbs().maxCoeff() < 1e-10);
  CHECK((sh_rotation(A).band1.transpose() * sh_rotation(A).band1 - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <
        1e-10);
  // The degree argument only skips higher bands (band 1, closed form, is checked by the colours above).
  CHECK((sh_rotation(A, 2).band2 - sh_rotation(A, 3).band2).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(sh_rotation(A, 1).band2 == Eigen::Matrix<double, 5, 5>::Identity());
}

TEST_CASE("transport by an affine map gives J Σ Jᵀ and keeps identity exact", "[splat][transport]") {
  Rng rng(3);
  Gaussians g = test::random_gaussians(50, 3, rng);
  const Gaussians before = g;
  // Identity: every Gaussian unchanged (rotation up to the quaternion's sign).
  for (int i = 0; i < 50; ++i)
    CHECK(transport_gaussian(g, i, before.means.row(i).cast<double>().transpose(), Eigen::Matrix3d::Identity()));
  for (int i = 0; i < 50; ++i) {
    CHECK((covariance(g, i) - covariance(before, i)).norm() <= 1e-6 * covariance(before, i).norm());
    std::array<float, 3> a{g.log_scales(i, 0), g.log_scales(i, 1), g.log_scales(i, 2)},
        b{before.log_scales(i, 0), before.log_scales(i, 1), before.log_scales(i, 2)};
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    for (int k = 0; k < 3; ++k) CHECK(a[k] == Approx(b[k]).margin(1e-5));
    CHECK((g.sh.row(i) - before.sh.row(i)).cwiseAbs().maxCoeff() < 1e-6);
  }
  // A random affine map: Σ' = J Σ Jᵀ to 1e-5 relative.
  g = before;
  Eigen::Matrix3d J;
  J << 1.3, 0.2, -0.4, 0.1, 0.7, 0.3, 0.2, -0.5, 1.1;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d mu = J * before.means.row(i).cast<double>().transpose();
    CHECK(transport_gaussian(g, i, mu, J));
    const Eigen::Matrix3d expect = J * covariance(before, i).cast<double>() * J.transpose();
    CHECK((covariance(g, i).cast<double>() - expect).norm() <= 1e-5 * expect.norm());
    CHECK((g.means.row(i).cast<double>().transpose() - mu).norm() < 1e-6);
    CHECK(g.opacity_logits(i) == before.opacity_logits(i));
  }
  // A mirror flips det J: reported, and the Gaussian still gets the mirrored covariance.
  g = before;
  const Eigen::Matrix3d M = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  CHECK_FALSE(transport_gaussian(g, 0, Eigen::Vector3d::Zero(), M));
  const Eigen::Matrix3d expect = M * covariance(before, 0).cast<double>() * M.transpose();
  CHECK((covariance(g, 0).cast<double>() - expect).norm() <= 1e-5 * expect.norm());
}

TEST_CASE("polar_rotation: the polar factor of any Jacobian, a rotation for reflections too", "[splat][transport]") {
  Rng rng(11);
  for (int t = 0; t < 200; ++t) {
    Eigen::Matrix3d J;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) J(a, b) = (a == b) + 0.6 * rng.normal();
    if (t % 50 == 7) J.col(2) = 1e-9 * J.col(0) + J.col(1);  // nearly singular
    const Eigen::Matrix3d P = polar_rotation(J);
    CHECK((P.transpose() * P - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(P.determinant() == Approx(1).margin(1e-12));
    // The SVD's U Vᵀ (with the weakest direction flipped for a reflection), independently.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d U = svd.matrixU();
    if ((U * svd.matrixV().transpose()).determinant() < 0) U.col(2) = -U.col(2);
    CHECK((P - U * svd.matrixV().transpose()).cwiseAbs().maxCoeff() < 1e-9);
    if (J.determinant() > 1e-6) {  // then Pᵀ J is symmetric positive definite
      const Eigen::Matrix3d H = P.transpose() * J;
      CHECK((H - H.transpose()).cwiseAbs().maxCoeff() < 1e-12 * J.norm());
    }
  }
  // The band-3 system sh_rotation solves is well conditioned.
  CHECK(sh_rotation_condition() < 10);
}

TEST_CASE("a rotation turns the highlights with the geometry", "[splat][transport]") {
  Rng rng(4);
  Gaussians g = test::random_gaussians(20, 3, rng);
  const Gaussians before = g;
  const Eigen::Matrix3d R = random_rotation(rng), S = 1.7 * R;  // a similarity: rotation part R
  CHECK((polar_rotation(S) - R).cwiseAbs().maxCoeff() < 1e-12);
  for (int i = 0; i < 20; ++i) {
    transport_gaussian(g, i, Eigen::Vector3d::Zero(), S);
    for (int t = 0; t < 5; ++t) {
      Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      d.normalize();
      // Seen along R·d after the edit = seen along d before.
      const auto now = eval_sh_color(3, &g.sh(i, 0), static_cast<float>((R * d).x()), static_cast<float>((R * d).y()),
                                     static_cast<float>((R * d).z()));
      const auto was = eval_sh_color(3, &before.sh(i, 0), static_cast<float>(d.x()), static_cast<float>(d.y()),
                                     static_cast<float>(d.z()));
      for (int ch = 0; ch < 3; ++ch) CHECK(now[ch] == Approx(was[ch]).margin(1e-5));
    }
  }
}

TEST_CASE("transport_gaussians: one loop for any centre map, outside kept, dropped or deformed", "[splat][transport]") {
  Rng rng(35);
  const Gaussians rest = test::random_gaussians(3000, 2, rng);
  Eigen::Matrix3d A;
  A << 1.2, 0.1, 0, -0.2, 0.9, 0.3, 0.05, 0, 1.1;
  const Eigen::Vector3d b(0.3, -0.1, 0.2);
  // The domain: x > 0. Outside it the map still gives y and J, as Outside::Deform needs.
  std::atomic<int> tasks{0};
  const auto map_for_task = [&]() -> CentreMap {
    ++tasks;
    return [&](Eigen::Index, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& J) {
      y = A * x + b;
      J = A;
      return x.x() > 0;
    };
  };
  std::vector<Eigen::Index> in, out;
  double disp_max = 0;
  for (Eigen::Index i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d x = rest.means.row(i).cast<double>().transpose();
    (x.x() > 0 ? in : out).push_back(i);
    if (x.x() > 0) disp_max = std::max(disp_max, (A * x + b - x).norm());
  }
  REQUIRE(in.size() > 1000);
  REQUIRE(out.size() > 1000);
  // Each moved Gaussian is what transport_gaussian makes of it alone.
  auto expect_moved = [&](const Gaussians& g, Eigen::Index gi, Eigen::Index ri) {
    Gaussians one = rest;
    const Eigen::Vector3d x = rest.means.row(ri).cast<double>().transpose();
    transport_gaussian(one, ri, A * x + b, A);
    CHECK(g.means.row(gi) == one.means.row(ri));
    CHECK(g.rotations.row(gi) == one.rotations.row(ri));
    CHECK(g.log_scales.row(gi) == one.log_scales.row(ri));
    CHECK(g.sh.row(gi) == one.sh.row(ri));
  };

  TransportOptions o;
  o.grain = 128;
  std::size_t last_done = 0, calls = 0;
  o.progress = [&](std::size_t done, std::size_t total) {
    CHECK(total == static_cast<std::size_t>(rest.size()));
    last_done = done, ++calls;
  };
  Gaussians kept = rest;
  const DeformStats k = transport_gaussians(kept, map_for_task, o);
  CHECK(tasks >= 3000 / 128);
  CHECK(calls >= 1);
  CHECK(last_done == static_cast<std::size_t>(rest.size()));
  CHECK(k.gaussians == 3000);
  CHECK(k.inside == in.size());
  CHECK(k.moved == in.size());
  CHECK(k.outside_kept == out.size());
  CHECK(k.dropped == 0);
  CHECK(k.inverted == 0);
  CHECK(k.det_min == Approx(A.determinant()).epsilon(1e-12));
  CHECK(k.det_max == Approx(A.determinant()).epsilon(1e-12));
  CHECK(k.displacement_max == Approx(disp_max).epsilon(1e-12));
  for (Eigen::Index i : out) {
    CHECK(kept.means.row(i) == rest.means.row(i));
    CHECK(kept.rotations.row(i) == rest.rotations.row(i));
  }
  for (Eigen::Index i : {in.front(), in[in.size() / 2], in.back()}) expect_moved(kept, i, i);

  o.outside = Outside::Drop;
  Gaussians dropped = rest;
  const DeformStats d = transport_gaussians(dropped, map_for_task, o);
  CHECK(d.dropped == out.size());
  REQUIRE(dropped.size() == static_cast<Eigen::Index>(in.size()));
  for (std::size_t j : {std::size_t(0), in.size() / 3, in.size() - 1})
    expect_moved(dropped, static_cast<Eigen::Index>(j), in[j]);

  o.outside = Outside::Deform;
  Gaussians all = rest;
  const DeformStats a = transport_gaussians(all, map_for_task, o);
  CHECK(a.moved == 3000);
  CHECK(a.inside == in.size());
  CHECK(a.outside_deformed == out.size());
  for (Eigen::Index i : {out.front(), out.back(), in.front()}) expect_moved(all, i, i);

  // A map that turns space inside out is counted as inverting.
  const CentreMap mirror = [](Eigen::Index, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& J) {
    J = Eigen::Vector3d(-1, 1, 1).asDiagonal();
    y = J * x;
    return true;
  };
  Gaussians mirrored = rest;
  const DeformStats m = transport_gaussians(mirrored, [&] { return mirror; });
  CHECK(m.inverted == 3000);
  CHECK(m.det_max == -1);
}

TEST_CASE("transport_batch: every SIMD kernel, any batch, the same bits; hard maps through the scalar path",
          "[splat][transport]") {
  Rng rng(21);
  for (int degree : {0, 1, 2, 3}) {
    const Gaussians before = test::random_gaussians(203, degree, rng);
    // Smooth maps, strong shears, a reflection, a singular and a nearly singular map, the identity.
    std::vector<Eigen::Matrix3d> js(203);
    std::vector<Eigen::Vector3d> mus(203);
    std::vector<Eigen::Index> idx(203);
    for (int i = 0; i < 203; ++i) {
      idx[i] = i;
      mus[i] = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
      Eigen::Matrix3d J;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) J(a, b) = (a == b) + (i % 3 == 0 ? 0.8 : 0.1) * rng.normal();
      if (i == 17) J = Eigen::Vector3d(-1, 1, 1).asDiagonal();
      if (i == 40) J.col(2) = J.col(0);
      if (i == 41) J.col(2) = J.col(0) + 1e-10 * J.col(1);
      if (i == 99) J.setIdentity();
      js[i] = J;
    }
    // One at a time (transport_gaussian), the reference below.
    Gaussians one = before;
    for (int i = 0; i < 203; ++i) transport_gaussian(one, i, mus[i], js[i]);
    for (SimdLevel level : {SimdLevel::Sse2, SimdLevel::Avx2, SimdLevel::Avx512}) {
      if (!simd_supported(level)) continue;
      Gaussians all = before;
      transport_batch(all, idx.data(), idx.size(), mus.data(), js.data(), level);
      CHECK(all.means == one.means);
      CHECK(all.rotations == one.rotations);
      CHECK(all.log_scales == one.log_scales);
      CHECK(all.sh == one.sh);
    }
    // Properties of the result: Σ' = J Σ Jᵀ; band 1 turned by the polar rotation (colour seen along Pd
    // after = along d before, for the band-1 part through the DC term's colour unchanged).
    for (int i = 0; i < 203; ++i) {
      const Eigen::Matrix3d expect = js[i] * covariance(before, i).cast<double>() * js[i].transpose();
      if (i == 40 || i == 41) continue;  // singular: Σ' has a zero axis, floored
      CHECK((covariance(one, i).cast<double>() - expect).norm() <= 2e-5 * expect.norm());
      CHECK((one.means.row(i).cast<double>().transpose() - mus[i]).norm() < 1e-5);
      if (degree > 0 && js[i].determinant() > 0) {
        const Eigen::Matrix3d P = polar_rotation(js[i]);
        Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
        d.normalize();
        const Eigen::Vector3d pd = P * d;
        const auto now = eval_sh_color(degree, &one.sh(i, 0), float(pd.x()), float(pd.y()), float(pd.z()));
        const auto was = eval_sh_color(degree, &before.sh(i, 0), float(d.x()), float(d.y()), float(d.z()));
        for (int ch = 0; ch < 3; ++ch) CHECK(now[ch] == Approx(was[ch]).margin(2e-5));
      }
    }
    // The identity leaves the Gaussian as it was, to float rounding of the refactored covariance
    // (the kernel works in float: a log-scale within two of its float steps, 2e-6 of σ² at e⁻⁵).
    CHECK((covariance(one, 99) - covariance(before, 99)).norm() <= 3e-6 * covariance(before, 99).norm());
    CHECK((one.sh.row(99) - before.sh.row(99)).cwiseAbs().maxCoeff() < 1e-6);
  }
}
