// Signal transfer through a cage (CageNet's C_VW): linear signals reproduced by MVC, constants by
// Green, labels carried by argmax, and pooling back onto the cage recovering what was sent.
#include <sd/core/coords/transfer.h>
#include <sd/core/error.h>
#include <sd/core/rng.h>

#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

namespace {
// Points inside the unit-sphere cage (radius < 0.8), and a few outside for MVC.
Eigen::MatrixX3d inside_points(int n, Rng& rng) {
  Eigen::MatrixX3d P(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d x;
    do x = Eigen::Vector3d(rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8));
    while (x.norm() > 0.8);
    P.row(i) = x.transpose();
  }
  return P;
}
// Points on the cage's surface shrunk by `shrink` towards the centre: a target that the cage
// envelopes closely, as CageNet's cages envelope their meshes.
Eigen::MatrixX3d near_surface_points(const Mesh& cage, int n, double shrink, Rng& rng) {
  Eigen::MatrixX3d P(n, 3);
  for (int i = 0; i < n; ++i) {
    const Eigen::Index f = static_cast<Eigen::Index>(rng.uniform() * cage.F.rows()) % cage.F.rows();
    double a = rng.uniform(), b = rng.uniform();
    if (a + b > 1) a = 1 - a, b = 1 - b;
    const Eigen::Vector3d x = cage.V.row(cage.F(f, 0)).transpose() * (1 - a - b) +
                              cage.V.row(cage.F(f, 1)).transpose() * a + cage.V.row(cage.F(f, 2)).transpose() * b;
    P.row(i) = (shrink * x).transpose();
  }
  return P;
}
}  // namespace

TEST_CASE("MVC transfer reproduces constant and linear signals; Green the constants", "[core][transfer]") {
  const Mesh cage = test::sphere_cage(0.35);
  Rng rng(3);
  Eigen::MatrixX3d P = inside_points(300, rng);
  P.conservativeResize(305, 3);
  for (int k = 0; k < 5; ++k) P.row(300 + k) = Eigen::RowVector3d(1.5 + k, -0.4, 0.2);  // outside: MVC extrapolate
  // Two channels: 2x − y + 0.5z + 3 and the constant 7.
  Eigen::MatrixXd S(cage.V.rows(), 2);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i)
    S(i, 0) = 2 * cage.V(i, 0) - cage.V(i, 1) + 0.5 * cage.V(i, 2) + 3, S(i, 1) = 7;
  const Eigen::MatrixXd out = transfer_to_points(cage, S, P);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    CHECK(out(i, 0) == Approx(2 * P(i, 0) - P(i, 1) + 0.5 * P(i, 2) + 3).margin(1e-9));
    CHECK(out(i, 1) == Approx(7).margin(1e-9));
  }
  const Eigen::MatrixXd green = transfer_to_points(cage, S, P.topRows(300), TransferCoords::Green);
  double linear_off = 0;
  for (Eigen::Index i = 0; i < 300; ++i) {
    CHECK(green(i, 1) == Approx(7).margin(1e-9));
    linear_off = std::max(linear_off, std::abs(green(i, 0) - (2 * P(i, 0) - P(i, 1) + 0.5 * P(i, 2) + 3)));
  }
  CHECK(linear_off > 1e-3);  // the documented difference: Green's ψ terms carry part of the position
  CHECK_THROWS_WITH(transfer_to_points(cage, Eigen::MatrixXd::Zero(3, 1), P), Catch::Contains("the signal has 3 rows"));
}

TEST_CASE("labels go from the cage to the points by argmax, and back by pooling", "[core][transfer]") {
  const Mesh cage = test::sphere_cage(0.35);
  std::vector<int> labels(static_cast<std::size_t>(cage.V.rows()));
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i)
    labels[static_cast<std::size_t>(i)] = cage.V(i, 0) > 0.2 ? 1 : cage.V(i, 1) > 0 ? 2 : 0;
  Rng rng(8);
  const Eigen::MatrixX3d P = inside_points(4000, rng);
  const std::vector<int> got = transfer_labels(cage, labels, 3, P);
  // Well inside a part, the part's label.
  int checked = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d x = P.row(i).transpose();
    if (x.norm() < 0.6) continue;  // near the centre every part is as far
    int want = -1;
    if (x.x() > 0.45)
      want = 1;
    else if (x.x() < -0.1 && x.y() > 0.25)
      want = 2;
    else if (x.x() < -0.1 && x.y() < -0.25)
      want = 0;
    if (want < 0) continue;
    CHECK(got[static_cast<std::size_t>(i)] == want);
    ++checked;
  }
  CHECK(checked > 200);
  // Round trip cage → a target it envelopes closely → cage: the target's one-hot labels pooled back
  // give most vertices their label again (those on a part's border may flip).
  const Eigen::MatrixX3d Q = near_surface_points(cage, 6000, 0.95, rng);
  const std::vector<int> on_target = transfer_labels(cage, labels, 3, Q);
  Eigen::MatrixXd onehot = Eigen::MatrixXd::Zero(Q.rows(), 3);
  for (Eigen::Index i = 0; i < Q.rows(); ++i) onehot(i, on_target[static_cast<std::size_t>(i)]) = 1;
  const Eigen::MatrixXd pooled = pool_to_cage(cage, Q, onehot, 1e-4);
  int same = 0;
  for (Eigen::Index v = 0; v < cage.V.rows(); ++v) {
    Eigen::Index best = 0;
    pooled.row(v).maxCoeff(&best);
    same += best == labels[static_cast<std::size_t>(v)];
  }
  INFO(same << " of " << cage.V.rows() << " labels back");
  CHECK(same >= 0.93 * cage.V.rows());
}

TEST_CASE("pooling recovers a cage signal from its transfer; refusals", "[core][transfer]") {
  const Mesh cage = test::sphere_cage(0.5);
  Rng rng(12);
  Eigen::MatrixXd S(cage.V.rows(), 1);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) S(i, 0) = std::sin(2 * cage.V(i, 0)) + cage.V(i, 1) * cage.V(i, 2);
  // Points near the cage's surface determine every vertex's value.
  const Eigen::MatrixX3d P = near_surface_points(cage, 3000, 0.97, rng);
  const Eigen::MatrixXd values = transfer_to_points(cage, S, P);
  const Eigen::MatrixXd back = pool_to_cage(cage, P, values, 1e-9);
  INFO("largest difference " << (back - S).cwiseAbs().maxCoeff());
  CHECK((back - S).cwiseAbs().maxCoeff() < 1e-6);
  // Heavy smoothing flattens it (the weight does something).
  const Eigen::MatrixXd flat = pool_to_cage(cage, P, values, 10.0);
  CHECK((flat - S).cwiseAbs().maxCoeff() > 0.05);
  CHECK_THROWS_WITH(pool_to_cage(cage, P, values.topRows(10)), Catch::Contains("10 values for 3000 points"));
  CHECK_THROWS_WITH(pool_to_cage(cage, P, values, -1.0), Catch::Contains("zero or positive"));
  CHECK_THROWS_WITH(transfer_labels(cage, std::vector<int>(cage.V.rows(), 5), 3, P), Catch::Contains("outside 0..2"));
}

TEST_CASE("harmonic fields: linear precision on a planar mesh, the boundary values kept, refusals",
          "[core][transfer]") {
  // A jittered planar grid: the cotangent Laplacian vanishes on linear functions of any planar
  // triangulation, so the harmonic extension of a linear boundary function is that function.
  const int n = 12;
  Rng rng(17);
  std::vector<double> xyz;
  std::vector<int> tris, fixed;
  std::vector<double> values;
  auto linear = [](double x, double y) { return 2 * x - 3 * y + 1; };
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      double x = i / double(n), y = j / double(n);
      const bool boundary = i == 0 || j == 0 || i == n || j == n;
      if (!boundary) x += rng.uniform(-0.3, 0.3) / n, y += rng.uniform(-0.3, 0.3) / n;
      xyz.insert(xyz.end(), {x, y, 0.0});
      if (boundary) fixed.push_back(j * (n + 1) + i), values.push_back(linear(x, y));
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      tris.insert(tris.end(), {a, b, d, a, d, c});
    }
  const Mesh plane = mesh_from_lists(xyz, tris);
  const Eigen::VectorXd f = harmonic_field(plane, fixed, values);
  for (Eigen::Index v = 0; v < plane.V.rows(); ++v)
    CHECK(f(v) == Approx(linear(plane.V(v, 0), plane.V(v, 1))).margin(1e-10));

  // On a closed cage: 0 and 1 at the extremes, values within [0, 1], and growing with height on
  // the whole (a field that ignored the shape, or the constraints, would not).
  const Mesh cage = test::sphere_cage(0.35);
  const Eigen::VectorXd h = harmonic_height(cage, Eigen::Vector3d::UnitY());
  Eigen::Index lo = 0, hi = 0;
  cage.V.col(1).minCoeff(&lo);
  cage.V.col(1).maxCoeff(&hi);
  CHECK(h(lo) == 0.0);
  CHECK(h(hi) == 1.0);
  CHECK(h.minCoeff() >= 0.0);
  CHECK(h.maxCoeff() <= 1.0);
  const Eigen::VectorXd y = cage.V.col(1);
  const double corr = ((h.array() - h.mean()) * (y.array() - y.mean())).sum() /
                      std::sqrt((h.array() - h.mean()).square().sum() * (y.array() - y.mean()).square().sum());
  CHECK(corr > 0.9);
  // Interior vertices are strictly between: the field is not a step.
  CHECK((h.array() > 0.05 && h.array() < 0.95).count() > cage.V.rows() / 2);

  const std::vector<int> bands = field_bands(h, 3);
  CHECK(bands[static_cast<std::size_t>(lo)] == 0);
  CHECK(bands[static_cast<std::size_t>(hi)] == 2);
  for (Eigen::Index v = 0; v < h.size(); ++v)
    CHECK(bands[static_cast<std::size_t>(v)] == std::min(2, int(std::floor(3 * h(v)))));

  // Two components, constraints on one: the other is undetermined.
  Mesh two = cage;
  two.V.conservativeResize(2 * cage.V.rows(), 3);
  two.V.bottomRows(cage.V.rows()) = cage.V.rowwise() + Eigen::RowVector3d(5, 0, 0);
  two.F.conservativeResize(2 * cage.F.rows(), 3);
  two.F.bottomRows(cage.F.rows()) = cage.F.array() + static_cast<int>(cage.V.rows());
  CHECK_THROWS_AS(harmonic_field(two, {static_cast<int>(lo), static_cast<int>(hi)}, {0.0, 1.0}), InvalidInput);
  CHECK_THROWS_AS(harmonic_field(cage, {}, {}), InvalidInput);
  CHECK_THROWS_AS(harmonic_field(cage, {0, 1}, {0.0}), InvalidInput);
  CHECK_THROWS_AS(harmonic_field(cage, {static_cast<int>(cage.V.rows())}, {0.0}), InvalidInput);
  CHECK_THROWS_AS(field_bands(h, 0), InvalidInput);
}

TEST_CASE("harmonic height on a mesh of several components fixes each at its normalized heights", "[core][transfer]") {
  const Mesh a = test::sphere_cage(0.35);
  Mesh two = a;
  // A second sphere, half the size, higher up: it spans heights 2.5..3.5 of the whole -1..3.5.
  two.V.conservativeResize(2 * a.V.rows(), 3);
  two.V.bottomRows(a.V.rows()) = (0.5 * a.V).rowwise() + Eigen::RowVector3d(4, 3, 0);
  two.F.conservativeResize(2 * a.F.rows(), 3);
  two.F.bottomRows(a.F.rows()) = a.F.array() + static_cast<int>(a.V.rows());
  const Eigen::VectorXd h = harmonic_height(two, Eigen::Vector3d::UnitY());
  const double lo = two.V.col(1).minCoeff(), hi = two.V.col(1).maxCoeff();
  const Eigen::VectorXd second = h.tail(a.V.rows());
  CHECK(second.minCoeff() == Approx((two.V.col(1).tail(a.V.rows()).minCoeff() - lo) / (hi - lo)).margin(1e-12));
  CHECK(second.maxCoeff() == Approx(1.0).margin(1e-12));
  CHECK(h.head(a.V.rows()).minCoeff() == 0.0);
  CHECK(h.head(a.V.rows()).maxCoeff() == Approx((a.V.col(1).maxCoeff() - lo) / (hi - lo)).margin(1e-12));
}
