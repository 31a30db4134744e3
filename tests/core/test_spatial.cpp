#include <catch2/catch.hpp>

#include <sd/core/error.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>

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
      best = std::min(best, std::sqrt(point_triangle_distance_sq(p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)))));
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
