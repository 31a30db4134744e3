#include <sd/core/error.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>

#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

TEST_CASE("closest points agree with brute force", "[core][spatial]") {
  const Mesh m = test::sphere_mesh(0.8, 0.1, 1.2);
  const MeshIndex idx(m);
  Rng rng(3);
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d p(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2));
    double best = INFINITY;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      best = std::min(
          best, std::sqrt(point_triangle_distance_sq(p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)))));
    const MeshIndex::Closest c = idx.closest_point(p);
    CHECK(c.distance == Approx(best).margin(1e-12));
    CHECK((c.point - p).norm() == Approx(c.distance));
    CHECK(std::abs(c.distance - std::abs(p.norm() - 0.8)) < 0.01);
  }
}

TEST_CASE("rays and inside/outside agree with winding numbers", "[core][spatial]") {
  const Mesh m = test::sphere_mesh(0.8, 0.1, 1.2);
  const MeshIndex idx(m);
  const MeshIndex::Hit h = idx.ray(Eigen::Vector3d(-3, 0.01, 0.02), Eigen::Vector3d(1, 0, 0));
  REQUIRE(h.hit);
  CHECK(h.t == Approx(2.2).margin(0.01));
  CHECK(idx.crossings(Eigen::Vector3d(-3, 0.01, 0.02), Eigen::Vector3d(1, 0, 0)) == 2);
  CHECK_FALSE(idx.ray(Eigen::Vector3d(-3, 2, 0), Eigen::Vector3d(1, 0, 0)).hit);
  Rng rng(8);
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d p(rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2));
    if (std::abs(p.norm() - 0.8) < 0.02) continue;
    CHECK(idx.inside(p) == (winding_number(m, p) > 0.5));
  }
  Mesh empty;
  CHECK_THROWS_AS(MeshIndex(empty), InvalidInput);
}

TEST_CASE("winding numbers of many points match the per-point sum, on and off the surface", "[core][spatial]") {
  // Enough points for the grid path of winding_numbers: a closed torus (genus 1, so cells inside
  // the hole and inside the tube differ), and the same torus with faces removed (open: the
  // per-point sum everywhere).
  const Mesh torus =
      mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.25; },
                    Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.08);
  Rng rng(21);
  const int n = 20000;
  Eigen::MatrixX3d pts(n, 3);
  for (int i = 0; i < n; ++i) {
    if (i % 4 == 0) {
      // On or just off the surface: a vertex, moved by up to 1e-3.
      const Eigen::Index v = static_cast<Eigen::Index>(rng.uniform(0, static_cast<double>(torus.V.rows()) - 1e-9));
      pts.row(i) =
          torus.V.row(v) + 1e-3 * Eigen::RowVector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    } else {
      pts.row(i) << rng.uniform(-1.1, 1.1), rng.uniform(-0.5, 0.5), rng.uniform(-1.1, 1.1);
    }
  }
  const Eigen::VectorXd w = winding_numbers(torus, pts);
  int inside = 0, worst_i = -1;
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const double exact = winding_number(torus, pts.row(i).transpose());
    if (std::abs(w(i) - exact) > worst) worst = std::abs(w(i) - exact), worst_i = i;
    inside += exact > 0.5;
  }
  INFO("worst point " << worst_i);
  CHECK(worst < 1e-9);
  CHECK(inside > n / 10);  // both sides are well represented
  CHECK(inside < n / 2);
  Mesh open = torus;
  open.F.conservativeResize(torus.F.rows() - 40, 3);
  const Eigen::VectorXd wo = winding_numbers(open, pts);
  worst = 0;
  for (int i = 0; i < n; ++i) worst = std::max(worst, std::abs(wo(i) - winding_number(open, pts.row(i).transpose())));
  CHECK(worst < 1e-12);
}

TEST_CASE("Metro-like distances: zero for identical surfaces, the offset for nested spheres", "[core][metrics]") {
  const Mesh a = test::sphere_mesh(0.6, 0.05, 1.2);
  const SurfaceDistances same = surface_distances(a, a, 20000);
  CHECK(same.hausdorff() < 1e-12);
  const Mesh b = test::sphere_mesh(0.7, 0.05, 1.2);
  const SurfaceDistances d = surface_distances(a, b, 20000);
  CHECK(d.hausdorff() == Approx(0.1).margin(0.01));
  CHECK(d.mean() == Approx(0.1).margin(0.005));
  CHECK(d.rms() >= d.mean());
  CHECK(d.diagonal == Approx(std::sqrt(3.0) * 1.2).margin(0.05));
}

TEST_CASE("hinted closest points, fast-built indices and ray start distances give the same answers",
          "[core][spatial]") {
  const Mesh m = test::sphere_mesh(0.8, 0.1, 1.2);
  const MeshIndex idx(m), fast(m, true);
  Rng rng(5);
  int hint = -1;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d p(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2));
    const MeshIndex::Closest a = idx.closest_point(p), b = idx.closest_point(p, hint),
                             c = fast.closest_point(p, k % 7 == 0 ? -1 : hint);
    CHECK(b.distance == Approx(a.distance).margin(1e-12));
    CHECK(c.distance == Approx(a.distance).margin(1e-12));
    // A hint far from p (the previous point's face) bounds the search and does not change it.
    hint = a.face;
    const Eigen::Vector3d d = Eigen::Vector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)).normalized();
    const MeshIndex::Hit r = idx.ray(p, d), s = fast.ray(p, d);
    CHECK(r.hit == s.hit);
    if (r.hit && s.hit) CHECK(r.t == Approx(s.t).margin(1e-5));
    // tmin steps over the first hit: the next one is farther, or none.
    if (r.hit) {
      const MeshIndex::Hit after = idx.ray(p, d, std::numeric_limits<double>::infinity(), r.t + 1e-6);
      if (after.hit) CHECK(after.t > r.t);
    }
  }
}
