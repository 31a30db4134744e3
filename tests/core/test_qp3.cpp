// The 3-variable QP solver against CGAL's exact QP solver (Gmpzf arithmetic) on random and
// degenerate edge umbrellas, as the enveloping collapse produces them.
#include <CGAL/Gmpzf.h>
#include <CGAL/QP_functions.h>
#include <CGAL/QP_models.h>
#include <sd/core/cage/qp3.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <vector>

using namespace sd;

namespace {

struct Exact {
  bool feasible;
  double objective;
  Eigen::Vector3d x;
};

Exact solve_cgal(const Eigen::Matrix3d& H, const Eigen::Vector3d& g, const Eigen::MatrixX3d& A,
                 const Eigen::VectorXd& b) {
  CGAL::Quadratic_program<double> qp(CGAL::LARGER, false, 0, false, 0);  // free variables, Ax ≥ b
  for (int i = 0; i < A.rows(); ++i) {
    for (int j = 0; j < 3; ++j) qp.set_a(j, i, A(i, j));
    qp.set_b(i, b(i));
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j <= i; ++j) qp.set_d(i, j, H(i, j));  // CGAL takes 2D for the objective xᵀDx
    qp.set_c(i, g(i));
  }
  const auto s = CGAL::solve_quadratic_program(qp, CGAL::Gmpzf());
  Exact e{!s.is_infeasible(), 0, Eigen::Vector3d::Zero()};
  if (s.is_optimal()) {
    e.objective = CGAL::to_double(s.objective_value());
    int k = 0;
    for (auto it = s.variable_values_begin(); it != s.variable_values_end(); ++it) e.x(k++) = CGAL::to_double(*it);
  }
  return e;
}

// Edge umbrella of a random bumpy star: the faces around vertices a and b of a small patch,
// with outward normals; constraints n·x ≥ n·p and the QEM quadric of those planes.
struct Umbrella {
  Eigen::MatrixX3d A;
  Eigen::VectorXd b;
  Eigen::Matrix3d H;
  Eigen::Vector3d g;
};

Umbrella make_umbrella(Rng& rng, double bump, bool flat, double scale) {
  const int ka = 3 + static_cast<int>(rng.next() % 5), kb = 3 + static_cast<int>(rng.next() % 5);
  const Eigen::Vector3d a(-0.5, 0, 0), b(0.5, 0, 0);
  // Ring around the edge: points on a circle in the xy plane, a's side then b's side.
  std::vector<Eigen::Vector3d> ring;
  const int n = ka + kb;
  for (int k = 0; k < n; ++k) {
    const double t = 2 * M_PI * k / n;
    Eigen::Vector3d p(1.2 * std::cos(t), 1.0 * std::sin(t), flat ? 0.0 : bump * rng.normal());
    ring.push_back(p);
  }
  std::vector<std::array<Eigen::Vector3d, 3>> faces;
  // Faces (centre, ring k, ring k+1) with the centre a or b depending on the side, plus the two
  // faces sharing the edge.
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d& c = std::cos(2 * M_PI * (k + 0.5) / n) < 0 ? a : b;
    faces.push_back({c, ring[k], ring[(k + 1) % n]});
  }
  Umbrella u;
  u.A.resize(static_cast<Eigen::Index>(faces.size()), 3);
  u.b.resize(static_cast<Eigen::Index>(faces.size()));
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  const Eigen::Vector3d shift(rng.normal(), rng.normal(), rng.normal());
  for (std::size_t f = 0; f < faces.size(); ++f) {
    Eigen::Vector3d p0 = scale * (faces[f][0] + shift), p1 = scale * (faces[f][1] + shift),
                    p2 = scale * (faces[f][2] + shift);
    Eigen::Vector3d nrm = (p1 - p0).cross(p2 - p0);
    if (nrm.z() < 0) nrm = -nrm;  // outward = +z side of the patch
    nrm.normalize();
    u.A.row(static_cast<Eigen::Index>(f)) = nrm.transpose();
    u.b(static_cast<Eigen::Index>(f)) = nrm.dot(p0);
    Eigen::Vector4d plane(nrm.x(), nrm.y(), nrm.z(), -nrm.dot(p0));
    Q += plane * plane.transpose();
  }
  // QEM objective x̄ᵀQx̄ plus a small pull to the edge midpoint (Q is singular on flat patches).
  const Eigen::Vector3d mid = scale * shift;
  const double lambda = 1e-6 * (1.0 + Q.topLeftCorner<3, 3>().trace());
  u.H = 2.0 * (Q.topLeftCorner<3, 3>() + lambda * Eigen::Matrix3d::Identity());
  u.g = 2.0 * (Q.topRightCorner<3, 1>() - lambda * mid);
  return u;
}

int check_against_cgal(const Umbrella& u) {
  const Qp3Result r = solve_qp3(u.H, u.g, u.A, u.b);
  const Exact e = solve_cgal(u.H, u.g, u.A, u.b);
  REQUIRE(r.feasible == e.feasible);
  if (!e.feasible) return -1;
  const double f = 0.5 * r.x.dot(u.H * r.x) + u.g.dot(r.x);
  CHECK(f == Approx(e.objective).epsilon(1e-9).margin(1e-9 * (1 + u.b.cwiseAbs().maxCoeff())));
  CHECK((r.x - e.x).norm() <= 1e-6 * (1 + e.x.norm()));
  CHECK(r.max_violation <= 1e-10 * (1 + u.b.cwiseAbs().maxCoeff()));
  return r.active;
}

}  // namespace

TEST_CASE("solve_qp3 agrees with CGAL's exact QP solver on random umbrellas", "[core][qp]") {
  Rng rng(2024);
  int by_active[4] = {0, 0, 0, 0};
  for (int trial = 0; trial < 1500; ++trial) {
    INFO("trial " << trial);
    const double scale = std::exp(rng.uniform(-3, 3));
    Umbrella u = make_umbrella(rng, 0.3, false, scale);
    if (trial % 5 == 0) u.g -= u.H * Eigen::Vector3d(0, 0, 20 * scale);  // optimum well above: nothing active
    const int active = check_against_cgal(u);
    if (active >= 0) ++by_active[active];
  }
  // The cases exercise every size of active set.
  INFO("active set sizes " << by_active[0] << " " << by_active[1] << " " << by_active[2] << " " << by_active[3]);
  for (int k = 0; k < 4; ++k) CHECK(by_active[k] > 30);
}

TEST_CASE("solve_qp3 on degenerate umbrellas: flat, duplicated, nearly flat, infeasible", "[core][qp]") {
  Rng rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    INFO("flat trial " << trial);
    check_against_cgal(make_umbrella(rng, 0.0, true, 1.0));
  }
  for (int trial = 0; trial < 300; ++trial) {
    INFO("nearly flat trial " << trial);
    check_against_cgal(make_umbrella(rng, 1e-7, false, 1.0));
  }
  for (int trial = 0; trial < 200; ++trial) {
    INFO("duplicated trial " << trial);
    Umbrella u = make_umbrella(rng, 0.3, false, 1.0);
    const Eigen::Index m = u.A.rows();
    u.A.conservativeResize(2 * m, 3);
    u.b.conservativeResize(2 * m);
    u.A.bottomRows(m) = u.A.topRows(m);
    u.b.tail(m) = u.b.head(m);
    check_against_cgal(u);
  }
  // Two opposite half-spaces with a gap: x ≥ 1 and −x ≥ 1 — no solution (a singular umbrella).
  Umbrella u;
  u.A.resize(3, 3);
  u.A << 1, 0, 0, -1, 0, 0, 0, 1, 0;
  u.b.resize(3);
  u.b << 1, 1, 0;
  u.H = Eigen::Matrix3d::Identity();
  u.g = Eigen::Vector3d::Zero();
  check_against_cgal(u);
  CHECK_FALSE(solve_qp3(u.H, u.g, u.A, u.b).feasible);
  // Touching half-spaces x ≥ 1 and −x ≥ −1: exactly the plane x = 1.
  u.b << 1, -1, 0;
  check_against_cgal(u);
  CHECK(solve_qp3(u.H, u.g, u.A, u.b).x.x() == Approx(1.0));
}

TEST_CASE("solve_qp3 rejects a non positive definite H", "[core][qp]") {
  Eigen::MatrixX3d A(1, 3);
  A << 1, 0, 0;
  Eigen::VectorXd b(1);
  b << 0;
  CHECK_THROWS(solve_qp3(Eigen::Matrix3d::Zero(), Eigen::Vector3d::Zero(), A, b));
}
