#include <sd/core/cage/build.h>
#include <sd/core/cage/proxy.h>
#include <sd/core/cage/region.h>
#include <sd/core/cage/simplify.h>
#include <sd/core/cage/tighten.h>
#include <sd/core/cage/verify.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/mesh/winding.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <map>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
Mesh implicit(const ScalarField& f, double step, double box = 1.2) {
  return mesh_implicit(f, Eigen::Vector3d::Constant(-box), Eigen::Vector3d::Constant(box), step);
}
double min_winding(const Mesh& cage, const Mesh& input) { return winding_numbers(cage, input.V).minCoeff(); }
}  // namespace

namespace {
Mesh bumpy_blob(double step) {
  return implicit(
      [](const Eigen::Vector3d& p) {
        return p.norm() - 0.7 - 0.15 * std::sin(5 * p.x()) * std::cos(4 * p.y()) - 0.1 * std::sin(6 * p.z());
      },
      step);
}

void enclosure_after_every_collapse(const Mesh& blob, bool sc, bool sn, int target) {
  CageOptions o;
  o.target_vertices = target;
  o.use_sc = sc;
  o.use_sn = sn;
  o.debug_check_enclosure = true;  // throws if an input vertex ever leaves the cage
  o.push_out = false;
  const SimplifiedCage built = simplify_envelope(blob, o);
  const Mesh& cage = built.cage;
  const CageStats& st = built.stats;
  INFO("S_c " << sc << " S_n " << sn << ": " << st.stop_reason);
  CHECK(st.output_vertices == static_cast<std::size_t>(target));
  CHECK(st.stop_reason == "target reached");
  const MeshReport r = check_mesh(cage);
  CHECK(r.closed());
  CHECK(r.manifold());
  CHECK(r.oriented());
  CHECK(r.signed_volume >= check_mesh(blob).signed_volume);
}
}  // namespace

TEST_CASE("enveloping simplification keeps the input inside after every collapse", "[core][cage]") {
  const Mesh blob = bumpy_blob(0.25);
  REQUIRE(check_mesh(blob).is_closed_outward_manifold());
  enclosure_after_every_collapse(blob, true, true, 30);
  enclosure_after_every_collapse(blob, false, false, 30);
}

TEST_CASE("enclosure after every collapse, finer input, every S_c/S_n combination", "[core][cage][slow]") {
  const Mesh blob = bumpy_blob(0.15);
  for (bool sc : {false, true})
    for (bool sn : {false, true}) enclosure_after_every_collapse(blob, sc, sn, 40);
}

TEST_CASE("cages of procedural shapes: sphere, torus, thin plate", "[core][cage]") {
  struct Shape {
    const char* name;
    ScalarField f;
    int n;
  };
  const Shape shapes[] = {
      {"sphere", [](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, 60},
      {"torus", [](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.22; }, 80},
      {"plate",
       [](const Eigen::Vector3d& p) {
         const Eigen::Vector3d q = p.cwiseAbs() - Eigen::Vector3d(0.8, 0.06, 0.6);
         return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - 0.02;
       },
       50},
  };
  for (const Shape& s : shapes) {
    const Mesh m = implicit(s.f, 0.05);
    CageOptions o;
    o.target_vertices = s.n;
    const SimplifiedCage built = simplify_envelope(m, o);
    const Mesh& cage = built.cage;
    const CageStats& st = built.stats;
    INFO(s.name << ": " << st.stop_reason << ", " << st.collapses << " collapses, " << st.stuck_faces << " stuck");
    CHECK(st.output_vertices == static_cast<std::size_t>(s.n));
    const MeshReport r = check_mesh(cage);
    CHECK(r.closed());
    CHECK(r.manifold());
    CHECK(r.oriented());
    CHECK(min_winding(cage, m) > 0.5);
    const CageVerification v = verify_cage(cage, m);
    INFO(v.verdict());
    CHECK(v.ok());
  }
}

TEST_CASE("far placements fall back to the feasible point nearest the edge, keeping every guarantee", "[core][cage]") {
  // With a tiny threshold nearly every QP optimum counts as far: the collapse then runs on the
  // fallback placements (after the ordinary ones) and must still reach the count with the input
  // enclosed after every collapse. With the rule off nothing is counted or replaced.
  const Mesh blob = bumpy_blob(0.25);
  CageOptions o;
  o.target_vertices = 30;
  o.debug_check_enclosure = true;  // throws if an input vertex ever leaves the cage
  // The feasible point nearest the midpoint lies on an umbrella plane: the face touching the
  // input there is pushed off it afterwards (3.1.4), as for any placement on a constraint.
  o.far_placement = 1e-3;
  const SimplifiedCage fb = simplify_envelope(blob, o);
  INFO(fb.stats.stop_reason);
  CHECK(fb.stats.output_vertices == 30);
  CHECK(fb.stats.far_placements > 0);
  CHECK(fb.stats.fallback_collapses > 0);
  CHECK(fb.stats.fallback_collapses <= fb.stats.collapses);
  INFO(verify_cage(fb.cage, blob).verdict());
  CHECK(verify_cage(fb.cage, blob).ok());
  o.far_placement = 0;
  const SimplifiedCage off = simplify_envelope(blob, o);
  CHECK(off.stats.output_vertices == 30);
  CHECK(off.stats.far_placements == 0);
  CHECK(off.stats.fallback_collapses == 0);
  // The default threshold (3/4 of the umbrella's radius, as the 2D end caps) leaves this smooth
  // blob's cage as it was: whatever it flags is never the collapse taken.
  o.far_placement = CageOptions{}.far_placement;
  const SimplifiedCage dflt = simplify_envelope(blob, o);
  CHECK(dflt.stats.fallback_collapses == 0);
  CHECK(dflt.cage.V.isApprox(off.cage.V));
}

TEST_CASE("verify_cage detects each violated guarantee", "[core][cage]") {
  const Mesh a = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.5; }, 0.1);
  const Mesh big = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.9; }, 0.15);
  CHECK(verify_cage(big, a).ok());
  // The input as its own cage: it touches the input everywhere.
  CHECK(verify_cage(a, a).intersects_input);
  // A cage smaller than the input: vertices outside and surfaces crossing.
  const CageVerification small = verify_cage(a, big);
  CHECK(small.vertices_outside > 0);
  // Two overlapping spheres as one mesh: self-intersecting.
  Mesh b = a;
  b.V.col(0).array() += 0.5;
  Mesh two;
  two.V.resize(a.V.rows() + b.V.rows(), 3);
  two.V << a.V, b.V;
  two.F.resize(a.F.rows() + b.F.rows(), 3);
  two.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  CHECK(verify_cage(two, a).self_intersecting);
  // Inverted orientation.
  Mesh inv = big;
  inv.F.col(1).swap(inv.F.col(2));
  CHECK_FALSE(verify_cage(inv, a).outward);
}

TEST_CASE("cages of the shared closed meshes meet every guarantee at 300 vertices", "[core][cage][real]") {
  const fs::path dir = test::shared_data() / "meshes";
  if (!fs::exists(dir)) {
    WARN("skipped: " << dir << " not found");
    return;
  }
  for (const char* name : {"bunny.off", "spot.obj", "fertility.off", "fandisk.obj"}) {
    const Mesh m = read_mesh(dir / name);
    CageOptions o;
    o.target_vertices = 300;
    const SimplifiedCage built = simplify_envelope(m, o);
    const Mesh& cage = built.cage;
    const CageStats& st = built.stats;
    const CageVerification v = verify_cage(cage, m);
    INFO(name << ": " << st.stop_reason << "; " << v.verdict());
    CHECK(st.output_vertices == 300);
    CHECK(v.ok());
    // Tightening keeps every guarantee and brings the cage closer (mean and one-sided max).
    Mesh tight = cage;
    Eigen::Vector3d lo, hi;
    bounding_box(m, lo, hi);
    CHECK(tighten_cage(tight, m, 1e-3 * 0.5 * (hi - lo).norm()) > 0);
    const CageVerification vt = verify_cage(tight, m);
    INFO("tightened: " << vt.verdict());
    CHECK(vt.ok());
    const SurfaceDistances d0 = surface_distances(m, cage, 20000), d1 = surface_distances(m, tight, 20000);
    CHECK(d1.mean() < d0.mean());
    // Every move brings a vertex closer, so no vertex ends farther than the farthest one was.
    const MeshIndex index(m);
    double far0 = 0, far1 = 0;
    for (Eigen::Index v = 0; v < cage.V.rows(); ++v) {
      far0 = std::max(far0, index.closest_point(cage.V.row(v).transpose()).distance);
      far1 = std::max(far1, index.closest_point(tight.V.row(v).transpose()).distance);
    }
    CHECK(far1 <= far0);
  }
}

TEST_CASE("tightening never sweeps over input, even a separate small component", "[core][cage]") {
  // Input: a sphere, plus a tiny tetrahedron between the sphere and one vertex of a loose cage.
  Mesh m = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.5; }, 0.08);
  Mesh cage =
      implicit([](const Eigen::Vector3d& p) { return p.cwiseAbs().sum() - 1.6; }, 0.4, 2.0);  // a coarse octahedron
  REQUIRE(check_mesh(cage).is_closed_outward_manifold());
  Eigen::Index far = 0;
  cage.V.rowwise().norm().maxCoeff(&far);
  const Eigen::Vector3d dir = cage.V.row(far).normalized();
  const Eigen::Vector3d c = 0.75 * cage.V.row(far).norm() * dir;  // on the way to the sphere
  Eigen::Vector3d a, b;
  a = dir.unitOrthogonal();
  b = dir.cross(a);
  const double r = 0.01;
  Mesh both;
  both.V.resize(m.V.rows() + 4, 3);
  both.V.topRows(m.V.rows()) = m.V;
  both.V.row(m.V.rows()) = (c + r * dir).transpose();
  both.V.row(m.V.rows() + 1) = (c - r * dir + r * a).transpose();
  both.V.row(m.V.rows() + 2) = (c - r * dir - 0.5 * r * a + r * b).transpose();
  both.V.row(m.V.rows() + 3) = (c - r * dir - 0.5 * r * a - r * b).transpose();
  both.F.resize(m.F.rows() + 4, 3);
  both.F.topRows(m.F.rows()) = m.F;
  const int o = static_cast<int>(m.V.rows());
  both.F.row(m.F.rows()) << o, o + 1, o + 2;
  both.F.row(m.F.rows() + 1) << o, o + 2, o + 3;
  both.F.row(m.F.rows() + 2) << o, o + 3, o + 1;
  both.F.row(m.F.rows() + 3) << o + 1, o + 3, o + 2;
  REQUIRE(verify_cage(cage, both).ok());
  Mesh tight = cage;
  CHECK(tighten_cage(tight, both, 1e-3) > 0);
  const CageVerification v = verify_cage(tight, both);
  INFO(v.verdict());
  CHECK(v.ok());
  // The far vertex could not pass the small component.
  CHECK((tight.V.row(far).transpose() - c).dot(dir) > 0);
}

TEST_CASE("simplify_envelope rejects bad input", "[core][cage][errors]") {
  const Mesh m = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, 0.2);
  CageOptions o;
  o.target_vertices = static_cast<int>(m.V.rows()) + 1;
  CHECK_THROWS_WITH(simplify_envelope(m, o), Catch::Contains("requested but the input has only"));
  o.target_vertices = 3;
  CHECK_THROWS_AS(simplify_envelope(m, o), InvalidInput);
  Mesh open = m;
  open.F = m.F.topRows(m.F.rows() - 1);
  o.target_vertices = 10;
  CHECK_THROWS_WITH(simplify_envelope(open, o), Catch::Contains("closed, manifold"));
}

namespace {
// Adjacent cage faces whose normals point almost opposite ways (the folds S_n is meant to avoid).
int opposite_pairs(const Mesh& c) {
  const Eigen::MatrixX3d n = face_normals(c);
  std::map<std::pair<int, int>, int> first;
  int count = 0;
  for (Eigen::Index f = 0; f < c.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = c.F(f, k), b = c.F(f, (k + 1) % 3);
      auto [it, added] = first.emplace(std::make_pair(std::min(a, b), std::max(a, b)), static_cast<int>(f));
      if (!added && n.row(f).dot(n.row(it->second)) < -0.5) ++count;
    }
  return count;
}
// Mean distance from cage vertices to the input surface (how tightly the cage hugs it).
double mean_vertex_distance(const Mesh& cage, const Mesh& m) {
  double sum = 0;
  for (Eigen::Index v = 0; v < cage.V.rows(); ++v) {
    double best = INFINITY;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      best = std::min(
          best, point_triangle_distance_sq(cage.V.row(v), m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2))));
    sum += std::sqrt(best);
  }
  return sum / cage.V.rows();
}
}  // namespace

TEST_CASE("the reach-ordered tail brings coarse cages closer to the input than the paper's order", "[core][cage]") {
  // Bumpy blobs: valleys between bumps, where a coarse cage spans tents. The farthest a cage gets
  // from the input (sampled over the cage) with the last collapses ordered by reach, against the
  // paper's S_c·S_n·QEM order throughout; the collapse itself (placement, constraints) is the same.
  double paper = 0, tail = 0;
  int cases = 0;
  for (double freq : {4.0, 5.0, 6.0}) {
    const Mesh blob = implicit(
        [freq](const Eigen::Vector3d& p) {
          return p.norm() - 0.7 - 0.15 * std::sin(freq * p.x()) * std::cos(4 * p.y()) - 0.1 * std::sin(6 * p.z());
        },
        0.08);
    const MeshIndex index(blob);
    for (int n : {60, 120}) {
      auto farthest = [&](const Mesh& cage) {
        double worst = 0;
        for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
          const Eigen::Vector3d a = cage.V.row(cage.F(f, 0)), b = cage.V.row(cage.F(f, 1)),
                                c = cage.V.row(cage.F(f, 2));
          for (int i = 0; i <= 8; ++i)
            for (int j = 0; i + j <= 8; ++j)
              worst = std::max(worst, index.closest_point(a + (i / 8.0) * (b - a) + (j / 8.0) * (c - a)).distance);
        }
        return worst;
      };
      CageOptions o;
      o.target_vertices = n;
      o.reach_tail = 0;
      const SimplifiedCage plain = simplify_envelope(blob, o);
      CHECK(plain.stats.reach_tail_from == 0);
      CHECK(plain.stats.reach_ordered == 0);
      o.reach_tail = 2;
      const SimplifiedCage reached = simplify_envelope(blob, o);
      // The order switched at 2N and made the last N collapses.
      CHECK(reached.stats.reach_tail_from == static_cast<std::size_t>(2 * n));
      CHECK(reached.stats.reach_ordered == static_cast<std::size_t>(n));
      CHECK(reached.stats.stop_reason == "target reached");
      const CageVerification v = verify_cage(reached.cage, blob);
      INFO(v.verdict());
      CHECK(v.ok());
      paper += farthest(plain.cage);
      tail += farthest(reached.cage);
      ++cases;
    }
  }
  INFO("farthest cage point, summed over " << cases << " cages: paper's order " << paper << ", reach tail " << tail);
  CHECK(tail < 0.9 * paper);
}

TEST_CASE("S_n avoids almost-opposite face pairs and S_c hugs the shape, as the paper describes",
          "[core][cage][real]") {
  const fs::path dir = test::shared_data() / "meshes";
  if (!fs::exists(dir)) {
    WARN("skipped: " << dir << " not found");
    return;
  }
  int opposite_without = 0, opposite_with = 0;
  double dist_without = 0, dist_with = 0;
  for (const char* name : {"bunny.off", "spot.obj", "fertility.off"}) {
    const Mesh m = read_mesh(dir / name);
    Eigen::Vector3d lo, hi;
    bounding_box(m, lo, hi);
    const double diag = (hi - lo).norm();
    for (int n : {60, 150}) {
      CageOptions o;
      o.target_vertices = n;
      o.reach_tail = 0;  // the paper's order throughout: S_n and S_c act on every collapse
      o.use_sc = false;
      o.use_sn = false;
      const Mesh plain = simplify_envelope(m, o).cage;
      o.use_sn = true;
      const Mesh with_sn = simplify_envelope(m, o).cage;
      opposite_without += opposite_pairs(plain);
      opposite_with += opposite_pairs(with_sn);
      if (n == 60) {
        o.use_sn = false;
        o.use_sc = true;
        const Mesh with_sc = simplify_envelope(m, o).cage;
        dist_without += mean_vertex_distance(plain, m) / diag;
        dist_with += mean_vertex_distance(with_sc, m) / diag;
      }
    }
  }
  INFO("opposite pairs without/with S_n: " << opposite_without << " / " << opposite_with
                                           << "; mean distance without/with S_c: " << dist_without << " / "
                                           << dist_with);
  CHECK(opposite_with < 0.7 * opposite_without);
  CHECK(dist_with < dist_without);
}

TEST_CASE("exact predicates for triangles sharing a vertex or an edge", "[core][cage]") {
  // Shared vertex at the origin first in both.
  const double t1[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const double apart[9] = {0, 0, 0, -1, 0, 0, 0, -1, 0};           // coplanar, opposite sector
  const double overlap[9] = {0, 0, 0, 1, 1, 0, 2, 0.5, 0};         // coplanar, sector overlaps
  const double above[9] = {0, 0, 0, 1, 0, 1, 0, 1, 1};             // tilted up: touches only at s
  const double through[9] = {0, 0, 0, 0.5, 0.5, -1, 0.5, 0.5, 1};  // crosses t1's interior
  CHECK_FALSE(triangles_meet_beyond_shared_vertex(t1, apart));
  CHECK(triangles_meet_beyond_shared_vertex(t1, overlap));
  CHECK_FALSE(triangles_meet_beyond_shared_vertex(t1, above));
  CHECK(triangles_meet_beyond_shared_vertex(t1, through));
  // Shared edge (0,0,0)-(1,0,0) first in both.
  const double e1[9] = {0, 0, 0, 1, 0, 0, 0.5, 1, 0};
  const double folded[9] = {1, 0, 0, 0, 0, 0, 0.3, 2, 0};  // coplanar, same side
  const double flat[9] = {1, 0, 0, 0, 0, 0, 0.5, -1, 0};   // coplanar, other side
  const double bent[9] = {1, 0, 0, 0, 0, 0, 0.5, 1, 1};
  CHECK(triangles_fold_on_shared_edge(e1, folded));
  CHECK_FALSE(triangles_fold_on_shared_edge(e1, flat));
  CHECK_FALSE(triangles_fold_on_shared_edge(e1, bent));
}

TEST_CASE("messy input through an offset proxy: open, several components", "[core][cage]") {
  // A sphere with a hole plus a separate small box: not closed, two components.
  Mesh s = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.6; }, 0.08);
  std::vector<int> keep;
  for (Eigen::Index f = 0; f < s.F.rows(); ++f)
    if (s.V.row(s.F(f, 0)).z() < 0.45) keep.push_back(static_cast<int>(f));
  Mesh open;
  open.V = s.V;
  open.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t k = 0; k < keep.size(); ++k) open.F.row(static_cast<Eigen::Index>(k)) = s.F.row(keep[k]);
  const Mesh box = implicit(
      [](const Eigen::Vector3d& p) { return (p - Eigen::Vector3d(0.95, 0, 0)).cwiseAbs().maxCoeff() - 0.1; }, 0.05);
  Mesh messy;
  messy.V.resize(open.V.rows() + box.V.rows(), 3);
  messy.V << open.V, box.V;
  messy.F.resize(open.F.rows() + box.F.rows(), 3);
  messy.F << open.F, (box.F.array() + static_cast<int>(open.V.rows())).matrix();
  REQUIRE_FALSE(check_mesh(messy).closed());

  const OffsetProxy op = offset_proxy(messy, {0.04, 0.8});
  const Mesh& proxy = op.surface;
  const ProxyStats& ps = op.stats;
  CHECK(check_mesh(proxy).is_closed_outward_manifold());
  CHECK(ps.components_kept >= 1);
  // The proxy encloses the input: every input vertex is inside it and about ε away.
  const MeshIndex proxy_index(proxy);
  int outside = 0;
  for (Eigen::Index f = 0; f < messy.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) outside += !proxy_index.inside(messy.V.row(messy.F(f, k)).transpose());
  CHECK(outside == 0);
  CageOptions o;
  o.target_vertices = 80;
  o.push_out = false;
  const Mesh cage = simplify_envelope(proxy, o).cage;
  const CageVerification v = verify_cage(cage, messy);
  INFO(v.verdict());
  CHECK(v.ok());
}

TEST_CASE("the proxy vertex budget grows the offset until the proxy has about that many vertices", "[core][cage]") {
  // A torus (tube radius 0.3 around a circle of radius 0.6): a proxy of a few thousand vertices at 1 %.
  const Mesh torus =
      implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.3; }, 0.05);
  ProxyOptions po;
  po.closing = 0;
  po.max_vertices = 0;
  const OffsetProxy fine = offset_proxy(torus, po);
  const double v0 = static_cast<double>(fine.surface.V.rows());
  REQUIRE(v0 > 3000);
  CHECK(fine.stats.budget == 0);
  CHECK(fine.stats.coarsened == 1);
  // A budget the fine proxy fits: the same proxy.
  po.max_vertices = static_cast<long>(1.3 * v0);
  const OffsetProxy roomy = offset_proxy(torus, po);
  CHECK(roomy.surface.V.rows() == fine.surface.V.rows());
  CHECK(roomy.stats.coarsened == 1);
  CHECK(roomy.stats.offset == Approx(fine.stats.offset));
  // A third of it: ε about √3 times larger, the vertex count near the budget, still closed and
  // around the input.
  po.max_vertices = static_cast<long>(v0 / 3);
  const OffsetProxy coarse = offset_proxy(torus, po);
  CHECK(coarse.stats.budget == po.max_vertices);
  CHECK(coarse.stats.coarsened > 1.5);
  CHECK(coarse.stats.coarsened < 2.0);
  CHECK(coarse.stats.offset == Approx(coarse.stats.coarsened * fine.stats.offset));
  const double v = static_cast<double>(coarse.surface.V.rows());
  CHECK(v > 0.7 * static_cast<double>(po.max_vertices));
  CHECK(v < 1.3 * static_cast<double>(po.max_vertices));
  CHECK(check_mesh(coarse.surface).is_closed_outward_manifold());
  const MeshIndex index(coarse.surface);
  int outside = 0;
  for (Eigen::Index i = 0; i < torus.V.rows(); ++i) outside += !index.inside(torus.V.row(i).transpose());
  CHECK(outside == 0);
  // The automatic budget: 40 per cage vertex, at least 10,000.
  CHECK(auto_proxy_budget(50) == 10000);
  CHECK(auto_proxy_budget(300) == 12000);
  CHECK(auto_proxy_budget(1000) == 40000);
}

TEST_CASE("the offset proxy's closing fills a narrow tunnel, so a coarse cage need not keep the handle",
          "[core][cage]") {
  // A fat torus: tube radius 0.45 around a circle of radius 0.6, its hole 0.3 across (0.24 after
  // the proxy's offset of 1 % of the 3.1-unit diagonal).
  const Mesh torus =
      implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.45; }, 0.06);
  auto euler = [](const Mesh& m) { return m.V.rows() - m.F.rows() * 3 / 2 + m.F.rows(); };
  REQUIRE(euler(torus) == 0);
  ProxyOptions po;
  po.closing = 0;
  const OffsetProxy open = offset_proxy(torus, po);
  CHECK(euler(open.surface) == 0);  // the hole is kept
  CHECK(open.stats.closing == 0);
  CHECK(open.stats.closing_points == 0);
  po.closing = 0.06;  // 0.19 units: wider than the hole's radius
  const OffsetProxy closed = offset_proxy(torus, po);
  CHECK(check_mesh(closed.surface).is_closed_outward_manifold());
  CHECK(euler(closed.surface) == 2);  // genus 0: the hole is filled
  CHECK(closed.stats.closing == Approx(0.06 * open.stats.offset / 0.01));
  CHECK(closed.stats.closing_points > 0);
  // The closing only adds: the input and the unclosed proxy stay inside, the volume grows.
  const MeshIndex index(closed.surface);
  int outside = 0;
  for (Eigen::Index v = 0; v < torus.V.rows(); ++v) outside += !index.inside(torus.V.row(v).transpose());
  CHECK(outside == 0);
  CHECK(mesh_volume(closed.surface) > mesh_volume(open.surface));
  // build_cage picks the closing from the vertex count (0.3/sqrt(N) of the diagonal): at 30
  // vertices it fills the hole and the cage, genus 0, reaches the count with every guarantee.
  CHECK(auto_closing(30) == Approx(0.3 / std::sqrt(30.0)));
  BuildCageOptions bo;
  bo.proxy = ProxyMode::On;
  bo.simplify.target_vertices = 30;
  bo.verify = true;
  const BuiltCage c = build_cage(torus, bo);
  REQUIRE(c.proxy);
  CHECK(c.proxy->stats.closing == Approx(auto_closing(30) * open.stats.offset / 0.01));
  CHECK(c.cage.V.rows() == 30);
  CHECK(euler(c.cage) == 2);
  REQUIRE(c.verification);
  INFO(c.verification->verdict());
  CHECK(c.verification->ok());
}

TEST_CASE("regions for partial cages: sphere, box, plane, indices and the faces they select", "[core][cage]") {
  const Mesh m = implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, 0.2);
  Region sphere;
  sphere.kind = Region::Kind::Sphere;
  sphere.center = {0.8, 0, 0};
  sphere.radius = 0.5;
  const std::vector<bool> s = select_region(m, sphere);
  std::size_t in_sphere = 0;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    CHECK(s[i] == ((m.V.row(i) - Eigen::RowVector3d(0.8, 0, 0)).norm() <= 0.5));
    in_sphere += s[i];
  }
  CHECK(in_sphere > 0);
  CHECK(in_sphere < static_cast<std::size_t>(m.V.rows()));
  Region box;
  box.kind = Region::Kind::Box;
  box.lo = {1, 1, 1};  // corners in any order
  box.hi = {0, -1, -1};
  const std::vector<bool> b = select_region(m, box);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) CHECK(b[i] == (m.V(i, 0) >= 0));
  Region plane;
  plane.kind = Region::Kind::Plane;
  plane.normal = {0, 2, 0};  // not unit: n·v ≥ d in the same units
  plane.offset = 0.5;
  const std::vector<bool> p = select_region(m, plane);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) CHECK(p[i] == (m.V(i, 1) >= 0.25));
  Region list;
  list.kind = Region::Kind::Indices;
  list.indices = {0, 2, 2, 5};
  const std::vector<bool> l = select_region(m, list);
  CHECK(std::count(l.begin(), l.end(), true) == 3);
  CHECK((l[0] && l[2] && l[5] && !l[1]));
  const std::vector<bool> all = select_region(m, Region{});
  CHECK(std::count(all.begin(), all.end(), true) == m.V.rows());
  const Mesh patch = region_submesh(m, s);
  CHECK(patch.F.rows() > 0);
  CHECK(check_mesh(patch).boundary_edges > 0);
  list.indices = {1, 2, 99999};
  list.name = "bad.txt";
  CHECK_THROWS_WITH(select_region(m, list), Catch::Contains("bad.txt: vertex index 99999 out of range"));
  sphere.radius = 0;
  sphere.name = "tip";
  CHECK_THROWS_WITH(select_region(m, sphere), Catch::Contains("tip: a sphere needs a radius > 0"));
  plane.normal.setZero();
  CHECK_THROWS_WITH(select_region(m, plane), Catch::Contains("plane normal is zero"));
  CHECK_THROWS_WITH(region_submesh(m, std::vector<bool>(m.V.rows(), false)), Catch::Contains("selects no face"));
}

TEST_CASE("degenerate input faces count as the segments they are", "[core][cage]") {
  // A zero-area triangle (collinear points) piercing the triangle z = 0.
  const double tri[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const double needle[9] = {0.2, 0.2, -1, 0.2, 0.2, 1, 0.2, 0.2, 0.5};
  const double beside[9] = {2, 2, -1, 2, 2, 1, 2, 2, 0.5};
  const double dot_on[9] = {0.1, 0.1, 0, 0.1, 0.1, 0, 0.1, 0.1, 0};
  CHECK(triangles_intersect_exact(tri, needle));
  CHECK(triangles_intersect_exact(needle, tri));
  CHECK_FALSE(triangles_intersect_exact(tri, beside));
  CHECK(triangles_intersect_exact(tri, dot_on));
  // Through verify_cage: a cube cage and an input made of one sliver poking out of it.
  Mesh cage = implicit([](const Eigen::Vector3d& p) { return p.cwiseAbs().maxCoeff() - 0.5; }, 0.25);
  Mesh sliver;
  sliver.V.resize(3, 3);
  sliver.V << 0, 0, 0, 0, 0, 0.9, 0, 0, 0.3;
  sliver.F.resize(1, 3);
  sliver.F << 0, 1, 2;
  CHECK(verify_cage(cage, sliver).intersects_input);
  sliver.V(1, 2) = 0.4;
  CHECK_FALSE(verify_cage(cage, sliver).intersects_input);
}
