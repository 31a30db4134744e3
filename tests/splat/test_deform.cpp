// Deforming Gaussians through a cage: identity, exact affine edits, outside handling, errors.
#include <catch2/catch.hpp>

#include <sd/core/implicit.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>

#include <Eigen/Geometry>

#include <cmath>

using namespace sd;

namespace {
Mesh sphere_cage() {
  return mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 1.0; }, Eigen::Vector3d::Constant(-1.3),
                       Eigen::Vector3d::Constant(1.3), 0.35);
}
// n Gaussians inside the unit ball (radius ≤ 0.8) plus `outside` beyond it (radius 1.5).
Gaussians scene(int n, int outside, Rng& rng) {
  Gaussians g;
  g.resize(n + outside, 3);
  for (int i = 0; i < n + outside; ++i) {
    Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    const double r = i < n ? 0.8 * std::cbrt(rng.uniform()) : 1.5;
    g.means.row(i) = (r * d.normalized()).cast<float>().transpose();
    g.rotations.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal());
    for (int k = 0; k < 3; ++k) g.log_scales(i, k) = static_cast<float>(rng.uniform(-5, -3));
    for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.2 * rng.normal());
  }
  return g;
}
}  // namespace

TEST_CASE("an undeformed cage leaves every Gaussian as it was", "[splat][deform]") {
  Rng rng(5);
  const Mesh cage = sphere_cage();
  Gaussians g = scene(200, 0, rng);
  const Gaussians before = g;
  DeformStats st;
  deform_gaussians(g, cage, cage, {}, &st);
  CHECK(st.inside == 200);
  CHECK(st.inverted == 0);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    CHECK((g.means.row(i) - before.means.row(i)).norm() < 1e-6);
    CHECK((covariance(g, i) - covariance(before, i)).norm() <= 1e-5 * covariance(before, i).norm());
    CHECK((g.sh.row(i) - before.sh.row(i)).cwiseAbs().maxCoeff() < 1e-5);
  }
}

TEST_CASE("an affine cage edit moves means and covariances exactly", "[splat][deform]") {
  Rng rng(6);
  const Mesh cage = sphere_cage();
  Mesh target = cage;
  Eigen::Matrix3d A;
  A << 1.4, 0.3, 0.0, -0.2, 0.9, 0.25, 0.1, 0.0, 0.7;
  const Eigen::Vector3d t(0.5, -0.2, 1.0);
  target.V = (cage.V * A.transpose()).rowwise() + t.transpose();
  Gaussians g = scene(200, 0, rng);
  const Gaussians before = g;
  deform_gaussians(g, cage, target);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d mu = A * before.means.row(i).cast<double>().transpose() + t;
    CHECK((g.means.row(i).cast<double>().transpose() - mu).norm() < 1e-5);
    const Eigen::Matrix3d expect = A * covariance(before, i).cast<double>() * A.transpose();
    CHECK((covariance(g, i).cast<double>() - expect).norm() <= 1e-5 * expect.norm());
  }
}

TEST_CASE("Gaussians outside the rest cage: keep, deform or drop", "[splat][deform]") {
  Rng rng(7);
  const Mesh cage = sphere_cage();
  Mesh target = cage;
  target.V.col(0) *= 2.0;
  const Gaussians base = scene(50, 10, rng);
  Gaussians kept = base, moved = base, dropped = base;
  DeformStats sk, sm, sd;
  deform_gaussians(kept, cage, target, {Outside::Keep}, &sk);
  deform_gaussians(moved, cage, target, {Outside::Deform}, &sm);
  deform_gaussians(dropped, cage, target, {Outside::Drop}, &sd);
  CHECK(sk.inside == 50);
  CHECK(sk.outside_kept == 10);
  CHECK(sm.outside_deformed == 10);
  CHECK(sd.dropped == 10);
  CHECK(dropped.size() == 50);
  for (Eigen::Index i = 50; i < 60; ++i) {
    CHECK(kept.means.row(i) == base.means.row(i));
    CHECK(moved.means(i, 0) == Approx(2.0 * base.means(i, 0)).margin(1e-4));  // the map is affine: it extrapolates exactly
  }
}

TEST_CASE("deformation refuses mismatched or broken cages", "[splat][deform][errors]") {
  const Mesh cage = sphere_cage();
  Gaussians g;
  g.resize(1, 0);
  Mesh fewer = cage;
  fewer.V = cage.V.topRows(cage.V.rows() - 1);
  CHECK_THROWS_WITH(deform_gaussians(g, cage, fewer), Catch::Contains("target has " + std::to_string(cage.V.rows() - 1) +
                                                                      " vertices, cage has " + std::to_string(cage.V.rows())));
  Mesh reordered = cage;
  reordered.F.row(0).swap(reordered.F.row(1));
  CHECK_THROWS_WITH(check_cage_pair(cage, reordered, "cage.obj", "edit.obj"), Catch::Contains("edit.obj does not have the faces"));
  Mesh open = cage;
  open.F = cage.F.topRows(cage.F.rows() - 1);
  CHECK_THROWS_WITH(deform_gaussians(g, open, open), Catch::Contains("closed, manifold"));
}
