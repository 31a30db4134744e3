// Mean value coordinates: partition of unity and linear precision everywhere, affine reproduction.
#include <sd/core/cage/simplify.h>
#include <sd/core/coords/check.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

using namespace sd;

namespace {
struct Case {
  const char* name;
  Mesh cage;
};

std::vector<Case> cages() {
  std::vector<Case> out;
  // A coarse sphere (convex) and a 64-vertex enveloping cage of a torus (non-convex, genus 1).
  out.push_back({"sphere", mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                         Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.3)});
  const Mesh torus =
      mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.25; },
                    Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.06);
  CageOptions o;
  o.target_vertices = 64;
  out.push_back({"torus cage", simplify_envelope(torus, o).cage});
  return out;
}

// Largest |Σw − 1| and ‖Σ w_i v_i − x‖ / scale over the points.
void check_precision(const Mesh& cage, const Eigen::MatrixX3d& pts, double tol, const char* where) {
  const WeightMatrix W = mean_value_coordinates(cage, pts);
  const double scale = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  double worst_sum = 0, worst_lin = 0;
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    worst_sum = std::max(worst_sum, std::abs(W.row(i).sum() - 1));
    const Eigen::Vector3d x = (W.row(i) * cage.V).transpose();
    worst_lin = std::max(worst_lin, (x - pts.row(i).transpose()).norm() / scale);
  }
  INFO(where << ": max |sum - 1| " << worst_sum << ", max linear-precision error " << worst_lin);
  CHECK(worst_sum < tol);
  CHECK(worst_lin < tol);
}
}  // namespace

TEST_CASE("mean value coordinates: partition of unity and linear precision everywhere", "[core][mvc]") {
  Rng rng(3);
  for (const Case& c : cages()) {
    INFO(c.name);
    REQUIRE_NOTHROW(check_cage(c.cage));
    const Eigen::Vector3d lo = c.cage.V.colwise().minCoeff(), hi = c.cage.V.colwise().maxCoeff();
    const double scale = (hi - lo).norm();
    // Interior points (rejection sampling by winding number).
    std::vector<Eigen::Vector3d> in;
    while (in.size() < 300) {
      const Eigen::Vector3d p(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
      if (winding_number(c.cage, p) > 0.5) in.push_back(p);
    }
    Eigen::MatrixX3d P(static_cast<Eigen::Index>(in.size()), 3);
    for (std::size_t i = 0; i < in.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = in[i].transpose();
    check_precision(c.cage, P, 1e-9, "interior");
    // On faces, just off them (both sides), at vertices, and outside (near and far).
    const Eigen::MatrixX3d N = face_normals(c.cage);
    const Eigen::Index nf = std::min<Eigen::Index>(c.cage.F.rows(), 200);
    Eigen::MatrixX3d on(nf, 3), near_in(nf, 3), near_out(nf, 3), out_near(nf, 3);
    for (Eigen::Index f = 0; f < nf; ++f) {
      double a = rng.uniform(), b = rng.uniform();
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const Eigen::Vector3d v0 = c.cage.V.row(c.cage.F(f, 0)), v1 = c.cage.V.row(c.cage.F(f, 1)),
                            v2 = c.cage.V.row(c.cage.F(f, 2));
      const Eigen::Vector3d p = v0 + a * (v1 - v0) + b * (v2 - v0), n = N.row(f).transpose();
      on.row(f) = p.transpose();
      near_in.row(f) = (p - 1e-7 * scale * n).transpose();
      near_out.row(f) = (p + 1e-7 * scale * n).transpose();
      out_near.row(f) = (p + 0.05 * scale * n).transpose();
    }
    check_precision(c.cage, on, 1e-9, "on faces");
    check_precision(c.cage, near_in, 1e-9, "just inside faces");
    check_precision(c.cage, near_out, 1e-9, "just outside faces");
    check_precision(c.cage, out_near, 1e-9, "outside, near");
    check_precision(c.cage, c.cage.V, 1e-12, "at vertices");
    Eigen::MatrixX3d far(50, 3);
    for (Eigen::Index i = 0; i < 50; ++i) {
      Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      far.row(i) = (0.5 * (lo + hi) + 2.0 * scale * d.normalized()).transpose();
    }
    check_precision(c.cage, far, 1e-9, "outside, far");
    // At a vertex the weights are its delta; on a face only that face's vertices carry weight.
    const WeightMatrix Wv = mean_value_coordinates(c.cage, c.cage.V.topRows(1));
    CHECK(Wv(0, 0) == Approx(1.0));
    CHECK(Wv.row(0).cwiseAbs().sum() == Approx(1.0));
    const WeightMatrix Wf = mean_value_coordinates(c.cage, on.topRows(1));
    double others = 0;
    for (Eigen::Index v = 0; v < c.cage.V.rows(); ++v)
      if (v != c.cage.F(0, 0) && v != c.cage.F(0, 1) && v != c.cage.F(0, 2)) others += std::abs(Wf(0, v));
    CHECK(others < 1e-12);
  }
}

TEST_CASE("mean value coordinates reproduce affine maps and stay positive in a convex cage", "[core][mvc]") {
  Rng rng(9);
  const Mesh cage = cages()[0].cage;
  Eigen::MatrixX3d P(200, 3);
  for (Eigen::Index i = 0; i < 200; ++i) {
    Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    P.row(i) = (0.7 * std::cbrt(rng.uniform()) * d.normalized()).transpose();  // inside the 0.8 sphere's cage
  }
  const WeightMatrix W = mean_value_coordinates(cage, P);
  CHECK(W.minCoeff() > 0);  // MVC are positive inside convex polyhedra
  Eigen::Matrix3d A;
  A << 1.2, 0.3, -0.1, 0.05, 0.8, 0.4, -0.2, 0.1, 1.5;
  const Eigen::Vector3d t(0.3, -1, 2);
  const Eigen::MatrixX3d moved = (cage.V * A.transpose()).rowwise() + t.transpose();
  const Eigen::MatrixX3d mapped = W * moved;
  const Eigen::MatrixX3d expect = (P * A.transpose()).rowwise() + t.transpose();
  CHECK((mapped - expect).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("mean value coordinates refuse cages that are not closed and oriented", "[core][mvc][errors]") {
  Mesh cage = cages()[0].cage;
  Mesh open = cage;
  open.F = cage.F.topRows(cage.F.rows() - 1);
  CHECK_THROWS_WITH(mean_value_coordinates(open, Eigen::MatrixX3d::Zero(1, 3)), Catch::Contains("closed, manifold"));
  Mesh flipped = cage;
  flipped.F.col(1).swap(flipped.F.col(2));
  CHECK_THROWS_WITH(check_cage(flipped, "edit.obj"), Catch::Contains("edit.obj"));
  CHECK_THROWS_AS(check_cage(Mesh{}), InvalidInput);
  // A degenerate (zero-area) face: one vertex moved onto the midpoint of the opposite edge.
  Mesh degenerate = cage;
  degenerate.V.row(cage.F(0, 0)) = 0.5 * (cage.V.row(cage.F(0, 1)) + cage.V.row(cage.F(0, 2)));
  CHECK_THROWS_WITH(check_cage(degenerate, "flat.obj"), Catch::Contains("flat.obj") && Catch::Contains("degenerate"));
  Mesh nan = cage;
  nan.V(2, 1) = std::nan("");
  CHECK_THROWS_WITH(check_cage(nan, "nan.obj"), Catch::Contains("non-finite"));
}

TEST_CASE("exact mean value coordinate gradients match finite differences and reproduce the identity", "[core][mvc]") {
  Rng rng(21);
  for (const Case& c : cages()) {
    INFO(c.name);
    const MvcEvaluator mvc(c.cage);
    const Eigen::Index nv = mvc.vertices();
    const double scale = mvc.scale();
    const Eigen::Vector3d lo = c.cage.V.colwise().minCoeff(), hi = c.cage.V.colwise().maxCoeff();
    const Eigen::MatrixX3d N = face_normals(c.cage);
    std::vector<std::pair<Eigen::Vector3d, const char*>> pts;
    while (pts.size() < 40) {
      const Eigen::Vector3d p(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
      if (winding_number(c.cage, p) > 0.5) pts.emplace_back(p, "interior");
    }
    for (int f = 0; f < 20; ++f) {
      const Eigen::Index face = static_cast<Eigen::Index>(rng.next() % static_cast<std::uint64_t>(c.cage.F.rows()));
      const Eigen::Vector3d centre =
          (c.cage.V.row(c.cage.F(face, 0)) + c.cage.V.row(c.cage.F(face, 1)) + c.cage.V.row(c.cage.F(face, 2)))
              .transpose() /
          3;
      pts.emplace_back(centre - 1e-3 * scale * N.row(face).transpose(), "just inside a face");
      pts.emplace_back(centre + 0.1 * scale * N.row(face).transpose(), "outside");
    }
    MvcEvaluator::Scratch s;
    std::vector<double> w(nv), g(3 * nv), wp(nv), wm(nv);
    for (const auto& [x, where] : pts) {
      INFO(where);
      mvc.evaluate(x, w.data(), g.data(), s);
      const Eigen::Map<const Eigen::Matrix<double, 3, Eigen::Dynamic>> G(g.data(), 3, nv);
      // Central differences (error O(h²)) at a step well inside the smooth region.
      const double h = 1e-5 * scale;
      Eigen::Matrix<double, 3, Eigen::Dynamic> F(3, nv);
      for (int j = 0; j < 3; ++j) {
        Eigen::Vector3d xp = x, xm = x;
        xp(j) += h, xm(j) -= h;
        mvc.evaluate(xp, wp.data(), nullptr, s);
        mvc.evaluate(xm, wm.data(), nullptr, s);
        for (Eigen::Index i = 0; i < nv; ++i) F(j, i) = (wp[i] - wm[i]) / (2 * h);
      }
      const double gmax = G.cwiseAbs().maxCoeff();
      INFO("max |grad| " << gmax << ", max |exact - finite difference| " << (G - F).cwiseAbs().maxCoeff());
      CHECK((G - F).cwiseAbs().maxCoeff() < 1e-5 * gmax);
      // Differentiating Σw = 1 and Σ w_i v_i = x: Σ∇w_i = 0, Σ v_i ∇w_iᵀ = I.
      CHECK(G.rowwise().sum().norm() * scale < 1e-8);
      CHECK((c.cage.V.transpose() * G.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-8);
    }
    // The Jacobian of an affine target is its matrix, everywhere.
    Eigen::Matrix3d A;
    A << 0.9, 0.2, 0.1, -0.3, 1.1, 0.0, 0.2, 0.4, 1.3;
    const Eigen::MatrixX3d moved = (c.cage.V * A.transpose()).rowwise() + Eigen::RowVector3d(1, 2, 3);
    for (const auto& [x, where] : pts) CHECK((mvc_jacobian(mvc, moved, x) - A).cwiseAbs().maxCoeff() < 1e-8);
  }
}

TEST_CASE("the sign of the unnormalized coordinates' sum classifies inside and outside", "[core][mvc]") {
  Rng rng(8);
  for (const Case& c : cages()) {
    INFO(c.name);
    const MvcEvaluator mvc(c.cage);
    const Eigen::Vector3d lo = c.cage.V.colwise().minCoeff(), hi = c.cage.V.colwise().maxCoeff(), m = hi - lo;
    MvcEvaluator::Scratch s;
    std::vector<double> w(mvc.vertices());
    int in = 0, out = 0;
    for (int i = 0; i < 400; ++i) {
      const Eigen::Vector3d p =
          lo - 0.3 * m +
          Eigen::Vector3d(rng.uniform() * 1.6 * m.x(), rng.uniform() * 1.6 * m.y(), rng.uniform() * 1.6 * m.z());
      const double wn = winding_number(c.cage, p);
      if (std::abs(wn - 0.5) < 0.05) continue;  // on the cage, up to rounding
      const double cls = mvc.evaluate(p, w.data(), nullptr, s, true);
      CHECK(cls == (wn > 0.5 ? 1.0 : 0.0));
      (wn > 0.5 ? in : out)++;
    }
    CHECK(in > 40);
    CHECK(out > 40);
    CHECK(mvc.evaluate(c.cage.V.row(3).transpose(), w.data(), nullptr, s, true) == 0.5);
  }
}
