// The control lattice (free-form deformation): affine maps and the identity reproduced, exact
// Jacobians (against central differences), trilinear continuity and locality, Bernstein support.
#include <sd/core/coords/lattice.h>
#include <sd/core/error.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

using namespace sd;

namespace {
Lattice sample_lattice() {
  Lattice L;
  L.n = Eigen::Vector3i(4, 3, 5);
  L.lo = Eigen::Vector3d(-1.0, 0.5, 2.0);
  L.hi = Eigen::Vector3d(1.5, 2.0, 3.0);
  return L;
}
Eigen::Vector3d random_inside(const Lattice& L, Rng& rng) {
  Eigen::Vector3d x;
  for (int a = 0; a < 3; ++a) x(a) = L.lo(a) + rng.uniform() * (L.hi(a) - L.lo(a));
  return x;
}
}  // namespace

TEST_CASE("lattice maps reproduce affine maps of the nodes and the identity, Jacobians included", "[core][lattice]") {
  const Lattice L = sample_lattice();
  const Eigen::MatrixX3d rest = L.rest_nodes();
  REQUIRE(rest.rows() == 60);
  CHECK(rest.row(L.index(3, 2, 4)).isApprox(L.hi.transpose()));
  Rng rng(7);
  Eigen::Matrix3d A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = (r == c ? 1.0 : 0.0) + 0.4 * (rng.uniform() - 0.5);
  const Eigen::Vector3d b(0.3, -0.7, 1.1);
  const Eigen::MatrixX3d affine = (rest * A.transpose()).rowwise() + b.transpose();
  for (LatticeBasis basis : {LatticeBasis::Trilinear, LatticeBasis::Bernstein}) {
    INFO((basis == LatticeBasis::Trilinear ? "trilinear" : "bernstein"));
    for (int t = 0; t < 200; ++t) {
      const Eigen::Vector3d x = t == 0 ? L.lo : t == 1 ? L.hi : random_inside(L, rng);
      Eigen::Vector3d y;
      Eigen::Matrix3d J;
      lattice_map(L, rest, basis, x, y, J);
      CHECK((y - x).norm() < 1e-12);
      CHECK((J - Eigen::Matrix3d::Identity()).norm() < 1e-12);
      lattice_map(L, affine, basis, x, y, J);
      CHECK((y - (A * x + b)).norm() < 1e-12);
      CHECK((J - A).norm() < 1e-12);
    }
  }
}

TEST_CASE("lattice Jacobians are the derivative of the map (central differences)", "[core][lattice]") {
  const Lattice L = sample_lattice();
  Rng rng(11);
  Eigen::MatrixX3d P = L.rest_nodes();
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    for (int a = 0; a < 3; ++a) P(i, a) += 0.15 * (rng.uniform() - 0.5);
  for (LatticeBasis basis : {LatticeBasis::Trilinear, LatticeBasis::Bernstein}) {
    for (int t = 0; t < 100; ++t) {
      // Away from trilinear cell faces (the derivative jumps there).
      Eigen::Vector3d x = random_inside(L, rng);
      Eigen::Vector3d y;
      Eigen::Matrix3d J, Jfd;
      lattice_map(L, P, basis, x, y, J);
      const double h = 1e-6;
      bool near_face = false;
      for (int a = 0; a < 3; ++a) {
        const double u = (x(a) - L.lo(a)) / (L.hi(a) - L.lo(a)) * (L.n(a) - 1);
        near_face = near_face || std::abs(u - std::round(u)) < 1e-4;
        Eigen::Vector3d xp = x, xm = x, yp, ym;
        xp(a) += h, xm(a) -= h;
        Eigen::Matrix3d unused;
        lattice_map(L, P, basis, xp, yp, unused);
        lattice_map(L, P, basis, xm, ym, unused);
        Jfd.col(a) = (yp - ym) / (2 * h);
      }
      if (basis == LatticeBasis::Trilinear && near_face) continue;
      CHECK((J - Jfd).cwiseAbs().maxCoeff() < 1e-6);
    }
  }
}

TEST_CASE("trilinear lattices are continuous and local; Bernstein ones move everything smoothly", "[core][lattice]") {
  const Lattice L = sample_lattice();
  Eigen::MatrixX3d P = L.rest_nodes();
  const Eigen::Index moved = L.index(1, 1, 2);
  P.row(moved) += Eigen::RowVector3d(0.2, -0.1, 0.05);
  // Across the cell face u_x = 1 the two cells agree.
  const double face_x = L.lo.x() + (L.hi.x() - L.lo.x()) / 3.0;
  for (double yz : {0.2, 0.5, 0.8}) {
    const Eigen::Vector3d a(face_x - 1e-12, L.lo.y() + yz * 1.5, L.lo.z() + yz),
        b(face_x + 1e-12, L.lo.y() + yz * 1.5, L.lo.z() + yz);
    Eigen::Vector3d ya, yb;
    Eigen::Matrix3d J;
    lattice_map(L, P, LatticeBasis::Trilinear, a, ya, J);
    lattice_map(L, P, LatticeBasis::Trilinear, b, yb, J);
    CHECK((ya - yb).norm() < 1e-9);
  }
  // A point in a cell the node is not a corner of: trilinear leaves it, Bernstein moves it.
  const Eigen::Vector3d far = L.lo + Eigen::Vector3d(0.9, 0.5, 0.5).cwiseProduct(L.hi - L.lo);
  Eigen::Vector3d y;
  Eigen::Matrix3d J;
  lattice_map(L, P, LatticeBasis::Trilinear, far, y, J);
  CHECK((y - far).norm() < 1e-12);
  lattice_map(L, P, LatticeBasis::Bernstein, far, y, J);
  CHECK((y - far).norm() > 1e-3);
  CHECK((y - far).norm() < 0.1);
  // And the moved node itself: trilinear interpolates it exactly at its rest position.
  lattice_map(L, P, LatticeBasis::Trilinear, L.rest_nodes().row(moved).transpose(), y, J);
  CHECK((y - P.row(moved).transpose()).norm() < 1e-12);
}

TEST_CASE("bad lattices are refused", "[core][lattice][errors]") {
  Lattice L = sample_lattice();
  L.n.x() = 1;
  CHECK_THROWS_WITH(check_lattice(L, "--lattice"),
                    Catch::Contains("--lattice: a lattice needs 2 to 256 nodes per axis, not 1"));
  L = sample_lattice();
  L.hi.y() = L.lo.y();
  CHECK_THROWS_WITH(check_lattice(L, "--lattice-box"), Catch::Contains("x0 < x1"));
}
