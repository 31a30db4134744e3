// Scenes deformed by a control lattice: an affine lattice edit is the affine map exactly (centres,
// J Σ Jᵀ, SH rotated as by a rigid transport), the rest lattice changes nothing to the bit, and
// Gaussians outside the box are kept.
#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/splat/deform.h>
#include <sd/splat/transport.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

TEST_CASE("a rotated lattice turns the scene rigidly: centres, covariances and SH as transport by R",
          "[splat][lattice]") {
  Rng rng(21);
  Gaussians g = test::random_gaussians(400, 3, rng);
  g.means *= 0.5f;
  const Lattice L = robust_lattice(g, Eigen::Vector3i(6, 5, 4));
  const Eigen::Vector3d c = 0.5 * (L.lo + L.hi);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Eigen::MatrixX3d rest = L.rest_nodes();
  Eigen::MatrixX3d turned(rest.rows(), 3);
  for (Eigen::Index i = 0; i < rest.rows(); ++i) turned.row(i) = (c + R * (rest.row(i).transpose() - c)).transpose();
  for (LatticeBasis basis : {LatticeBasis::Trilinear, LatticeBasis::Bernstein}) {
    INFO((basis == LatticeBasis::Trilinear ? "trilinear" : "bernstein"));
    Gaussians a = g, expected = g;
    const DeformStats st = deform_gaussians_lattice(a, L, turned, basis);
    CHECK(st.inside + st.outside_kept == static_cast<std::size_t>(g.size()));
    CHECK(st.inside > 300);  // the robust box leaves the far 1 % tails out
    CHECK(st.inverted == 0);
    CHECK(st.det_min == Approx(1).margin(1e-9));
    CHECK(st.det_max == Approx(1).margin(1e-9));
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      const Eigen::Vector3d x = g.means.row(i).transpose().cast<double>();
      if (!L.contains(x)) {
        CHECK(a.means.row(i) == g.means.row(i));  // kept as it was, to the bit
        CHECK(a.sh.row(i) == g.sh.row(i));
        continue;
      }
      transport_gaussian(expected, i, c + R * (x - c), R);
      CHECK((a.means.row(i) - expected.means.row(i)).cwiseAbs().maxCoeff() < 1e-5);
      CHECK((covariance(a, i) - covariance(expected, i)).cwiseAbs().maxCoeff() < 1e-6);
      CHECK((a.sh.row(i) - expected.sh.row(i)).cwiseAbs().maxCoeff() < 1e-4);
    }
  }
}

TEST_CASE("the rest lattice leaves the scene unchanged to the bit; a bad lattice is refused",
          "[splat][lattice][errors]") {
  Rng rng(4);
  Gaussians g = test::random_gaussians(200, 1, rng);
  const Lattice L = robust_lattice(g, Eigen::Vector3i(4, 4, 4));
  Gaussians same = g;
  const DeformStats st = deform_gaussians_lattice(same, L, L.rest_nodes(), LatticeBasis::Bernstein);
  CHECK(st.moved == 0);
  CHECK(same.means == g.means);
  CHECK(same.rotations == g.rotations);
  CHECK(same.log_scales == g.log_scales);
  CHECK(same.sh == g.sh);
  CHECK_THROWS_WITH(deform_gaussians_lattice(same, L, Eigen::MatrixX3d::Zero(10, 3), LatticeBasis::Trilinear),
                    Catch::Contains("the lattice has 64 nodes, the deformed nodes 10"));
  Lattice flat = L;
  flat.hi.z() = flat.lo.z();
  CHECK_THROWS_AS(deform_gaussians_lattice(same, flat, L.rest_nodes(), LatticeBasis::Trilinear), InvalidInput);
}
