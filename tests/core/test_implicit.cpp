#include <sd/core/cage/verify.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/sampling.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

using namespace sd;

namespace {
double signed_volume(const Mesh& m) {
  double v = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    v += m.V.row(m.F(f, 0)).dot(m.V.row(m.F(f, 1)).cross(m.V.row(m.F(f, 2)))) / 6.0;
  return v;
}

// Every directed edge appears once and its reverse once: closed, manifold, consistently oriented.
bool closed_oriented_manifold(const Mesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++directed[{m.F(f, k), m.F(f, (k + 1) % 3)}];
  for (const auto& [e, n] : directed) {
    if (n != 1) return false;
    auto it = directed.find({e.second, e.first});
    if (it == directed.end() || it->second != 1) return false;
  }
  return true;
}
}  // namespace

TEST_CASE("marching tetrahedra meshes a sphere closed, manifold and outward", "[core][implicit]") {
  const double r = 0.8;
  auto sphere = [&](const Eigen::Vector3d& p) { return p.norm() - r; };
  const Mesh m = mesh_implicit(sphere, Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.05);
  REQUIRE(m.F.rows() > 1000);
  CHECK(closed_oriented_manifold(m));
  const double vol = signed_volume(m);
  CHECK(vol == Approx(4.0 / 3.0 * M_PI * r * r * r).epsilon(0.02));  // positive: outward normals
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) CHECK(std::abs(m.V.row(v).norm() - r) < 0.01);
  // No slivers: every edge is a reasonable fraction of the grid step.
  double shortest = 1e30;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      shortest = std::min(shortest, (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm());
  CHECK(shortest > 0.02 * 0.05);
  // Euler characteristic of a sphere.
  CHECK(m.V.rows() - m.F.rows() * 3 / 2 + m.F.rows() == 2);
}

TEST_CASE("marching tetrahedra handles a torus (genus 1) and grid-exact zeros", "[core][implicit]") {
  auto torus = [](const Eigen::Vector3d& p) {
    const double q = std::hypot(p.x(), p.z()) - 0.6;
    return std::hypot(q, p.y()) - 0.25;
  };
  const Mesh m = mesh_implicit(torus, Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.05);
  CHECK(closed_oriented_manifold(m));
  CHECK(m.V.rows() - m.F.rows() * 3 / 2 + m.F.rows() == 0);
  // A plane through grid vertices (f == 0 exactly there) still gives a closed surface.
  auto box = [](const Eigen::Vector3d& p) { return p.cwiseAbs().maxCoeff() - 0.5; };
  const Mesh b = mesh_implicit(box, Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.25);
  CHECK(closed_oriented_manifold(b));
  // Linear interpolation chamfers the box's sharp edges and the snap away from grid vertices
  // moves its faces by 0.05 step: both shrink with the step.
  CHECK(signed_volume(b) > 0.75);
  CHECK(signed_volume(b) <= 1.0 + 1e-9);
}

TEST_CASE("surface sampling is area-uniform and deterministic", "[core][implicit]") {
  Mesh m;
  m.V.resize(4, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 3, 0;  // triangles of area 0.5 and 1.5
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 2, 3;
  const SurfaceSamples a = sample_surface(m, 20000, 5), b = sample_surface(m, 20000, 5);
  CHECK(a.points == b.points);
  const double area0 = 0.5, area1 = 0.5 * std::abs((1.0 * 3.0 - 1.0 * 0.0));
  const double frac0 = (a.faces.array() == 0).cast<double>().mean();
  CHECK(frac0 == Approx(area0 / (area0 + area1)).margin(0.015));
  for (Eigen::Index i = 0; i < a.points.rows(); ++i) CHECK(a.points(i, 2) == 0.0);
}

TEST_CASE("distance transform is the exact grid distance to the marked points", "[implicit][edt]") {
  GridSamples g = empty_grid(Eigen::Vector3d::Zero(), Eigen::Vector3d(1.1, 0.7, 0.9), 0.1, 0.0);
  Rng rng(3);
  std::vector<char> in(g.values.size(), 0);
  std::vector<Eigen::Vector3d> marked;
  for (int k = 0; k < 12; ++k) {
    const long i = static_cast<long>(rng.uniform() * g.nx), j = static_cast<long>(rng.uniform() * g.ny),
               l = static_cast<long>(rng.uniform() * g.nz);
    in[g.index(i, j, l)] = 1;
    marked.push_back(g.position(i, j, l));
  }
  const std::vector<double> d = distance_transform(g, in);
  double worst = 0;
  for (long l = 0; l < g.nz; ++l)
    for (long j = 0; j < g.ny; ++j)
      for (long i = 0; i < g.nx; ++i) {
        double best = INFINITY;
        for (const auto& m : marked) best = std::min(best, (g.position(i, j, l) - m).norm());
        worst = std::max(worst, std::abs(best - d[g.index(i, j, l)]));
      }
  CHECK(worst < 1e-12);
  CHECK(std::isinf(distance_transform(g, std::vector<char>(g.values.size(), 0))[0]));
}

TEST_CASE("closing fills a gap narrower than twice the radius and keeps a wider one", "[implicit][closing]") {
  // Two slabs |x| in [0.1, 0.5] apart by 0.2 (narrow pair) and a third beyond a 0.8 gap.
  auto slabs = [](const Eigen::Vector3d& p) {
    const double yz = std::max(std::abs(p.y()), std::abs(p.z())) - 0.4;
    const double left = std::max(yz, std::max(-0.5 - p.x(), p.x() + 0.1)),
                 right = std::max(yz, std::max(p.x() - 0.5, 0.1 - p.x()));
    const double far = std::max(yz, std::max(1.3 - p.x(), p.x() - 1.7));
    return std::min({left, right, far});
  };
  GridSamples g = sample_grid(slabs, Eigen::Vector3d(-1.2, -1, -1), Eigen::Vector3d(2.4, 1, 1), 0.05);
  auto inside = [&](double x) {
    const long i = std::lround((x - g.lo.x()) / g.step), j = std::lround(-g.lo.y() / g.step),
               k = std::lround(-g.lo.z() / g.step);
    return g.values[g.index(i, j, k)] < 0;
  };
  REQUIRE(!inside(0.0));
  REQUIRE(!inside(0.9));
  const std::size_t added = close_grid(g, 0.0, 0.2);
  CHECK(added > 0);
  CHECK(inside(0.0));   // the 0.2 gap is filled
  CHECK(!inside(0.9));  // the 0.8 gap stays
  CHECK(inside(0.3));   // what was inside stays inside
  CHECK(inside(1.5));
  CHECK(!inside(-0.7));  // no growth beyond the convex outside
}

TEST_CASE("a coarsened grid's level set encloses the fine one, which plain subsampling does not",
          "[implicit][coarsen]") {
  // Thin rods (radius 0.012, below every coarse step) and a blob, as a field that is not a
  // distance (scaled, anisotropic): the proof of enclosure must not lean on a Lipschitz bound.
  auto rods = [](const Eigen::Vector3d& p) {
    const double a = std::hypot(p.y() - 0.13, p.z() + 0.07) / 0.012 - 1;        // along x
    const double b = 3 * (std::hypot(p.x() + 0.21, p.z() - 0.11) / 0.012 - 1);  // along y
    const double blob =
        0.2 * ((p - Eigen::Vector3d(0.3, -0.2, 0.25)).cwiseQuotient(Eigen::Vector3d(0.2, 0.1, 0.15)).norm() - 1);
    const double box = std::max({std::abs(p.x()), std::abs(p.y()), std::abs(p.z())}) - 0.6;
    return std::max(std::min({a, b, blob}), box);
  };
  const double step = 0.01;
  const GridSamples fine = sample_grid(rods, Eigen::Vector3d::Constant(-0.75), Eigen::Vector3d::Constant(0.75), step);
  const Mesh fm = mesh_grid(fine, 0);
  REQUIRE(closed_oriented_manifold(fm));
  CHECK(count_grid_vertices(fine, 0) == static_cast<std::size_t>(fm.V.rows()));
  for (int c : {2, 3, 5}) {
    INFO("factor " << c);
    const GridSamples coarse = coarsen_grid(fine, c);
    CHECK(coarse.step == Approx(c * step));
    CHECK((coarse.lo - (fine.lo - Eigen::Vector3d::Constant(c * step))).norm() < 1e-12);
    // Each coarse point holds at most the fine value at the same place.
    for (long k = 1; k + 1 < coarse.nz; k += 7)
      for (long j = 1; j + 1 < coarse.ny; j += 5)
        for (long i = 1; i + 1 < coarse.nx; i += 3) {
          const long fi = c * (i - 1), fj = c * (j - 1), fk = c * (k - 1);
          if (fi >= fine.nx || fj >= fine.ny || fk >= fine.nz) continue;
          CHECK(coarse.values[coarse.index(i, j, k)] <= fine.values[fine.index(fi, fj, fk)]);
        }
    // Above both meshers' snaps (0.05 of each step), the coarse level set holds the fine one
    // strictly: every fine vertex inside, no face of one meeting a face of the other.
    const Mesh cm = mesh_grid(coarse, 0.06 * (step + coarse.step));
    REQUIRE(closed_oriented_manifold(cm));
    CHECK(count_grid_vertices(coarse, 0.06 * (step + coarse.step)) == static_cast<std::size_t>(cm.V.rows()));
    CHECK(winding_numbers(cm, fm.V).minCoeff() > 0.5);
    CHECK(cage_faces_meeting_input(cm, fm).empty());
    // And coarser: c² fewer vertices on the blob, fewer on the rods, which it thickens to about
    // a coarse step; at least c times fewer in all.
    CHECK(static_cast<double>(cm.V.rows()) < static_cast<double>(fm.V.rows()) / c);
  }
  // Plain subsampling (every third value, no minimum) loses the rods between its points.
  GridSamples sub;
  sub.lo = fine.lo;
  sub.step = 3 * step;
  sub.nx = (fine.nx - 1) / 3 + 1, sub.ny = (fine.ny - 1) / 3 + 1, sub.nz = (fine.nz - 1) / 3 + 1;
  sub.values.resize(static_cast<std::size_t>(sub.nx * sub.ny * sub.nz));
  for (long k = 0; k < sub.nz; ++k)
    for (long j = 0; j < sub.ny; ++j)
      for (long i = 0; i < sub.nx; ++i) sub.values[sub.index(i, j, k)] = fine.values[fine.index(3 * i, 3 * j, 3 * k)];
  const Mesh sm = mesh_grid(sub, 0.06 * (step + sub.step));
  const Eigen::VectorXd w = sm.F.rows() > 0 ? winding_numbers(sm, fm.V) : Eigen::VectorXd::Zero(fm.V.rows());
  CHECK(w.minCoeff() < 0.5);
}
