// ARAP on a cage: the energy vanishes under rigid motions and grows with a stretch; the Ceres
// cost's analytic Jacobians pass ceres::GradientChecker (on the quaternion manifold); solving
// ARAP with a few vertices held recovers a rigid motion that they prescribe.
// clang-format off
#include "ceres_catch.h"  // first: it drops glog's CHECK macros before Catch defines its own
#include <catch2/catch.hpp>
// clang-format on

#include <sd/core/error.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/optim/arap.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

using namespace sd;

namespace {
// A box with unequal sides (8 vertices, 12 triangles): its edges have three lengths.
Mesh stretched_box() {
  Mesh m = box_mesh(Eigen::Vector3d(-1, -0.5, -0.3), Eigen::Vector3d(1.2, 0.6, 0.4));
  return m;
}
}  // namespace

TEST_CASE("ARAP: the energy is zero under rigid motions and positive under a stretch", "[optim][arap]") {
  const Mesh rest = stretched_box();
  for (EdgeWeights w : {EdgeWeights::Uniform, EdgeWeights::Cotangent}) {
    const std::vector<ArapEdge> edges = arap_edges(rest, w);
    CHECK(edges.size() == 2 * 18);  // a triangulated box: 12 cube edges and 6 face diagonals, both ways
    Mesh moved = rest;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
    moved.V = (rest.V * R.transpose()).rowwise() + Eigen::RowVector3d(0.3, -2, 5);
    CHECK(arap_energy(rest, moved, edges) < 1e-20);
    const std::vector<Eigen::Matrix3d> Rs = arap_rotations(rest, moved, edges);
    for (const Eigen::Matrix3d& Ri : Rs) CHECK((Ri - R).norm() < 1e-12);
    Mesh stretched = rest;
    stretched.V.col(0) *= 1.1;
    CHECK(arap_energy(rest, stretched, edges) > 1e-3);
  }
  CHECK_THROWS_AS(arap_edges(Mesh{}, EdgeWeights::Uniform), InvalidInput);
}

TEST_CASE("ARAP: the Ceres cost's Jacobians pass the gradient checker", "[optim][arap][ceres]") {
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d e(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    ArapEdgeCost cost(e, rng.uniform(0.1, 2.0));
    double vi[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    double vj[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    Eigen::Vector4d q(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    q.normalize();
    double qd[4] = {q(0), q(1), q(2), q(3)};
    const double* params[3] = {vi, vj, qd};
    ceres::QuaternionManifold quaternion;
    const std::vector<const ceres::Manifold*> manifolds = {nullptr, nullptr, &quaternion};
    ceres::NumericDiffOptions nd;
    ceres::GradientChecker checker(&cost, &manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    // Probe's verdict is relative per entry, and the manifold makes some entries exactly zero
    // (d(R e) = −[R e]× δ has a zero diagonal), where numeric noise of 1e-16 counts as a 100 %
    // error; so the checker's analytic and numeric tangent-space Jacobians are compared here
    // against the size of the block.
    checker.Probe(params, 1e-7, &results);
    REQUIRE(results.local_jacobians.size() == 3);
    for (std::size_t b = 0; b < 3; ++b) {
      const auto& a = results.local_jacobians[b];
      const auto& n = results.local_numeric_jacobians[b];
      INFO("trial " << trial << ", block " << b << "\nanalytic\n" << a << "\nnumeric\n" << n);
      CHECK((a - n).cwiseAbs().maxCoeff() <= 1e-8 * std::max(1.0, n.cwiseAbs().maxCoeff()));
    }
  }
}

TEST_CASE("ARAP: held vertices moved rigidly carry the whole cage rigidly", "[optim][arap][ceres]") {
  const Mesh rest = stretched_box();
  const std::vector<ArapEdge> edges = arap_edges(rest, EdgeWeights::Cotangent);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::RowVector3d t(0.2, 0.1, -0.3);
  // Start from the rest cage; hold vertices 0, 1, 2 and 7 at their rigidly moved places.
  Eigen::MatrixX3d V = rest.V;
  std::vector<Eigen::Vector4d> q(static_cast<std::size_t>(V.rows()), Eigen::Vector4d(1, 0, 0, 0));
  const int held[] = {0, 1, 2, 7};
  for (int h : held) V.row(h) = rest.V.row(h) * R.transpose() + t;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = V;  // contiguous rows as parameter blocks
  ceres::Problem problem;
  for (const ArapEdge& e : edges) {
    const Eigen::Vector3d e0 = (rest.V.row(e.i) - rest.V.row(e.j)).transpose();
    problem.AddResidualBlock(new ArapEdgeCost(e0, e.weight), nullptr, P.row(e.i).data(), P.row(e.j).data(),
                             q[static_cast<std::size_t>(e.i)].data());
  }
  for (auto& qi : q) problem.SetManifold(qi.data(), new ceres::QuaternionManifold);
  for (int h : held) problem.SetParameterBlockConstant(P.row(h).data());
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 100;
  so.function_tolerance = 1e-16, so.gradient_tolerance = 1e-16, so.parameter_tolerance = 1e-16;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  INFO(summary.BriefReport());
  const Eigen::MatrixX3d expected = (rest.V * R.transpose()).rowwise() + t;
  CHECK((Eigen::MatrixX3d(P) - expected).cwiseAbs().maxCoeff() < 1e-6);
  for (int h : held) CHECK(Eigen::RowVector3d(P.row(h)) == Eigen::RowVector3d(V.row(h)));  // held vertices did not move
}

TEST_CASE("Laplacian: zero for a translation, its Jacobians pass the gradient checker", "[optim][laplacian][ceres]") {
  Rng rng(12);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d xi(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    std::vector<Eigen::Vector3d> rest_n;
    const int k = 3 + trial % 4;
    for (int n = 0; n < k; ++n) rest_n.emplace_back(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    LaplacianCost cost(xi, rest_n, rng.uniform(0.1, 2.0));
    // Everything moved by one translation: no residual.
    const Eigen::Vector3d t(0.3, -0.2, 0.5);
    std::vector<Eigen::Vector3d> moved{xi + t};
    for (const auto& x : rest_n) moved.push_back(x + t);
    std::vector<const double*> params;
    for (const auto& m : moved) params.push_back(m.data());
    double r[3];
    REQUIRE(cost.Evaluate(params.data(), r, nullptr));
    CHECK(Eigen::Map<Eigen::Vector3d>(r).norm() < 1e-12);
    // Only vertex i moved by u: the residual is √w u.
    moved[0] += Eigen::Vector3d(0.1, 0.0, -0.2);
    REQUIRE(cost.Evaluate(params.data(), r, nullptr));
    CHECK(Eigen::Map<Eigen::Vector3d>(r).norm() > 1e-3);
    for (auto& m : moved) m += Eigen::Vector3d(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2));
    ceres::NumericDiffOptions nd;
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker checker(&cost, no_manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    INFO(results.error_log);
    CHECK(checker.Probe(params.data(), 1e-9, &results));
  }
}

TEST_CASE("axis displacement: the motion along the axis, its Jacobian passes the gradient checker",
          "[optim][sketch][ceres]") {
  Rng rng(13);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Vector3d rest(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    const Eigen::Vector3d axis =
        Eigen::Vector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)).normalized();
    const double w = rng.uniform(0.1, 3.0);
    AxisDisplacementCost cost(rest, axis, w);
    // Moved within the plane across the axis: nothing; along it by d: √w d.
    Eigen::Vector3d side = axis.unitOrthogonal() * 0.4, moved = rest + side;
    const double* params[1] = {moved.data()};
    double r = 1;
    REQUIRE(cost.Evaluate(params, &r, nullptr));
    CHECK(std::abs(r) < 1e-12);
    moved = rest + side + 0.25 * axis;
    REQUIRE(cost.Evaluate(params, &r, nullptr));
    CHECK(std::abs(r - std::sqrt(w) * 0.25) < 1e-12);
    ceres::NumericDiffOptions nd;
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker checker(&cost, no_manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    INFO(results.error_log);
    CHECK(checker.Probe(params, 1e-9, &results));
  }
}
