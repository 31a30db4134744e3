// The splat proxy: a closed surface around the union of the Gaussians' kσ ellipsoids.
#include <sd/core/cage/proxy.h>
#include <sd/core/cage/verify.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>
#include <sd/splat/splat_cage.h>
#include <sd/splat/splat_proxy.h>
#include <sd/splat/synthetic.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>

using namespace sd;

namespace {
// Gaussians along two separate rings (two clusters) plus one faint and one isolated floater.
Gaussians two_rings(int per_ring, Rng& rng) {
  Gaussians g;
  g.resize(2 * per_ring + 2, 0);
  for (int i = 0; i < 2 * per_ring; ++i) {
    const double t = 2 * M_PI * (i % per_ring) / per_ring;
    const double cx = i < per_ring ? -1.0 : 1.0;
    g.means.row(i) << static_cast<float>(cx + 0.5 * std::cos(t)), static_cast<float>(0.5 * std::sin(t)),
        static_cast<float>(0.05 * rng.normal());
    Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    q.normalize();
    g.rotations.row(i) << static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
        static_cast<float>(q.z());
    g.log_scales.row(i) << std::log(0.06f), std::log(0.03f), std::log(0.01f);
    g.opacity_logits(i) = 2.0f;
  }
  const int faint = 2 * per_ring, floater = faint + 1;
  g.means.row(faint) << 0.0f, 3.0f, 0.0f;
  g.opacity_logits(faint) = -6.0f;  // opacity 0.0025
  g.means.row(floater) << 0.0f, -3.0f, 0.0f;
  g.opacity_logits(floater) = 2.0f;
  g.log_scales.row(faint).setConstant(std::log(0.05f));
  g.log_scales.row(floater).setConstant(std::log(0.05f));
  return g;
}
// A flat capture about half the default size (a few seconds for a cage).
FlatCaptureOptions small_flat_capture() {
  FlatCaptureOptions fo;
  fo.ground = 3000;
  fo.blades = 80;
  fo.flowers = 20;
  fo.fringe = 300;
  fo.floaters = 40;
  return fo;
}
}  // namespace

TEST_CASE("splat proxy encloses the selected Gaussians and drops what it reports", "[splat][proxy]") {
  Rng rng(5);
  const Gaussians g = two_rings(60, rng);
  SplatProxyOptions o;
  o.k = 2.0;
  o.offset = 0.01;
  o.resolution = 80;
  o.core = true;
  const SplatProxy p = splat_proxy(g, o);
  const MeshReport rep = check_mesh(p.surface);
  INFO(rep.summary());
  CHECK(rep.is_closed_outward_manifold());
  // The two rings are separate tori; the isolated floater (1 of 121 centres) is under the 1 %
  // component threshold and the faint one is below the opacity threshold.
  CHECK(rep.components == 2);
  CHECK(p.stats.below_opacity == 1);
  CHECK(p.stats.selected == 121);
  CHECK(p.stats.components_small == 1);
  CHECK(p.stats.centres_dropped == 1);
  REQUIRE(p.centres.rows() == 120);
  const Eigen::VectorXd w = winding_numbers(p.surface, p.centres);
  CHECK(w.minCoeff() > 0.5);
  // Points on each ellipsoid's kσ surface lie inside the proxy, and points well beyond reach do not.
  Eigen::MatrixX3d on(120 * 20, 3), off(120, 3);
  for (int i = 0; i < 120; ++i) {
    Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
    const Eigen::Vector3d a = o.k * g.log_scales.row(i).cast<double>().array().exp().transpose();
    const Eigen::Vector3d mu = g.means.row(i).cast<double>().transpose();
    for (int s = 0; s < 20; ++s) {
      Eigen::Vector3d u(rng.normal(), rng.normal(), rng.normal());
      u.normalize();
      on.row(i * 20 + s) = (mu + q.normalized().toRotationMatrix() * a.cwiseProduct(u)).transpose();
    }
    // 0.2 from the ring's centre: 0.3 from the ring, beyond every ellipsoid (≤ 0.12) + ε.
    const Eigen::Vector3d ring(mu.x() < 0 ? -1 : 1, 0, 0);
    off.row(i) = (ring + 0.2 * (mu - ring).normalized()).transpose();
    off(i, 2) = 0;
  }
  CHECK(winding_numbers(p.surface, on).minCoeff() > 0.5);
  CHECK(winding_numbers(p.surface, off).maxCoeff() < 0.5);
  // The core (ungrown union, floater included) is closed; the rings' part lies inside the grown
  // surface.
  const MeshReport core = check_mesh(p.core);
  CHECK(core.closed());
  // Two rings and the floater, plus possibly small voids between the ellipsoids of a ring.
  CHECK(check_mesh(outermost_components(p.core).mesh).components == 3);
  std::vector<Eigen::Index> ring_rows;
  for (Eigen::Index v = 0; v < p.core.V.rows(); ++v)
    if (std::abs(p.core.V(v, 1)) < 2) ring_rows.push_back(v);
  Eigen::MatrixX3d ring_core(static_cast<Eigen::Index>(ring_rows.size()), 3);
  for (std::size_t j = 0; j < ring_rows.size(); ++j)
    ring_core.row(static_cast<Eigen::Index>(j)) = p.core.V.row(ring_rows[j]);
  CHECK(ring_core.rows() > 1000);
  CHECK(winding_numbers(p.surface, ring_core).minCoeff() > 0.5);
}

TEST_CASE("splat proxy keeps far tiny Gaussians inside whatever the resolution", "[splat][proxy]") {
  Gaussians g;
  g.resize(3, 0);
  g.means << 0, 0, 0, 1, 0, 0, 0.5, 0.8, 0;
  g.log_scales.setConstant(std::log(1e-4f));  // far below any grid step
  g.opacity_logits.setConstant(3.0f);
  SplatProxyOptions o;
  o.offset = 0;
  o.min_component_fraction = 0;
  o.resolution = 12;
  const SplatProxy p = splat_proxy(g, o);
  CHECK(check_mesh(p.surface).is_closed_outward_manifold());
  CHECK(winding_numbers(p.surface, p.centres).minCoeff() > 0.5);
  CHECK(p.centres.rows() == 3);
}

TEST_CASE("splat proxy rejects scenes with nothing to enclose", "[splat][proxy][errors]") {
  Gaussians g;
  g.resize(4, 0);
  g.opacity_logits.setConstant(-10.0f);
  CHECK_THROWS_WITH(splat_proxy(g), Catch::Contains("no Gaussian reaches the opacity threshold"));
  SplatProxyOptions bad;
  bad.k = 0;
  CHECK_THROWS_WITH(splat_proxy(g, bad), Catch::Contains("must be positive"));
}

TEST_CASE("splat proxy core holds every centre, also inside larger Gaussians", "[splat][proxy]") {
  // A large Gaussian first, then small ones inside it (off its centre) and beside it: the core
  // (ungrown union) must hold each selected centre — a clamped interior value used to leave the
  // later Gaussians out of the core.
  Gaussians g;
  g.resize(6, 0);
  g.means << 0, 0, 0, 0.5, 0.1, 0, -0.4, -0.3, 0.2, 0.2, 0.6, -0.1, 3, 0, 0, 3.2, 0.1, 0;
  g.log_scales.row(0).setConstant(std::log(0.5f));
  for (int i = 1; i < 6; ++i) g.log_scales.row(i).setConstant(std::log(0.02f));
  g.opacity_logits.setConstant(2.0f);
  SplatProxyOptions o;
  o.core = true;
  o.min_component_fraction = 0;
  o.max_extent = 1;
  o.resolution = 32;
  const SplatProxy p = splat_proxy(g, o);
  REQUIRE(p.centres.rows() == 6);
  CHECK(check_mesh(p.core).closed());
  CHECK(winding_numbers(p.core, p.centres).minCoeff() > 0.5);
  // The big Gaussian's interior is solid core: points at half its 2σ radius are inside.
  Eigen::MatrixX3d half(6, 3);
  half << 0.5, 0, 0, -0.5, 0, 0, 0, 0.5, 0, 0, -0.5, 0, 0, 0, 0.5, 0, 0, -0.5;
  CHECK(winding_numbers(p.core, half).minCoeff() > 0.5);
}

TEST_CASE("splat proxy leaves a flat capture's fringe and floaters out and keeps its content",
          "[splat][proxy][capture]") {
  const FlatCaptureOptions fo = small_flat_capture();
  FlatCaptureParts parts;
  const Gaussians g = flat_capture(fo, &parts);
  SplatProxyOptions o;
  o.resolution = 48;
  const SplatProxy p = splat_proxy(g, o);
  std::vector<char> used(static_cast<std::size_t>(g.size()), 1);
  for (Eigen::Index i : p.left_out) used[static_cast<std::size_t>(i)] = 0;
  auto share = [&](Eigen::Index a, Eigen::Index b, bool opaque_only) {
    std::size_t n = 0, k = 0;
    for (Eigen::Index i = a; i < b; ++i) {
      if (opaque_only && sigmoid(g.opacity_logits(i)) < o.min_opacity) continue;
      ++n;
      k += used[static_cast<std::size_t>(i)];
    }
    return static_cast<double>(k) / static_cast<double>(std::max<std::size_t>(n, 1));
  };
  // The content above the opacity threshold is kept; most of the fringe and floaters are not.
  CHECK(share(0, parts.flowers_end, true) > 0.97);
  CHECK(share(parts.flowers_end, parts.fringe_end, false) < 0.6);
  CHECK(share(parts.fringe_end, parts.floaters_end, false) < 0.2);
  CHECK(p.stats.fringe > 50);
  CHECK(p.stats.sparse >= 30);
  CHECK(p.left_out.size() == p.stats.gaussians - static_cast<std::size_t>(p.centres.rows()));
  // The robust box is the tile's content (x, y in [0, 4]), not the fringe's reach beyond it.
  CHECK(p.stats.robust_lo.x() > -0.3);
  CHECK(p.stats.robust_hi.x() < 4.3);
  CHECK(p.stats.robust_lo.y() > -0.3);
  CHECK(p.stats.robust_hi.y() < 4.3);
  CHECK(winding_numbers(p.surface, p.centres).minCoeff() > 0.5);
}

TEST_CASE("a coarse cage of a flat capture has the count asked for, hugs it and keeps every guarantee",
          "[splat][cage][capture]") {
  // The failure this guards against: on thin, rough, many-handled proxies the collapse stalled
  // above the target with cages reaching far beyond the scene.
  const FlatCaptureOptions fo = small_flat_capture();
  const Gaussians g = flat_capture(fo);
  SplatCageOptions o;
  o.cage.simplify.target_vertices = 50;
  o.cage.verify = true;
  o.cage.measure = true;
  o.proxy.resolution = 48;
  o.keep_proxy = true;
  const SplatCage c = build_splat_cage(g, o);
  INFO(c.simplify.stop_reason);
  CHECK(c.cage.V.rows() == 50);
  CHECK(c.ok());
  CHECK(c.splat_proxy.closing > 0);
  REQUIRE(c.distances);
  CHECK(c.distances->hausdorff() < 0.15 * c.distances->diagonal);
  // The cage stays near the content: within the robust box grown by a quarter of its diagonal.
  Eigen::Vector3d lo, hi;
  bounding_box(c.cage, lo, hi);
  const Eigen::Vector3d rl = c.splat_proxy.robust_lo, rh = c.splat_proxy.robust_hi;
  const double margin = 0.25 * (rh - rl).norm();
  CHECK((lo.array() > rl.array() - margin).all());
  CHECK((hi.array() < rh.array() + margin).all());
  // What is left outside is counted: the left-out floaters and fringe, a small opacity share.
  CHECK(c.gaussians_outside > 0);
  CHECK(c.opacity_outside > 0);
  CHECK(c.opacity_outside < 0.05);
}

TEST_CASE("a coarsened splat proxy still encloses the fine union, and the budget picks the smallest factor that fits",
          "[splat][proxy][coarsen]") {
  const Gaussians g = flat_capture(small_flat_capture());
  SplatProxyOptions o;
  o.core = true;
  o.closing = 0.03;              // the coarse field takes the closed one where it is lower than the union's
  o.min_component_fraction = 0;  // every component kept: the whole core must be inside
  o.coarsen = 1;
  const SplatProxy fine = splat_proxy(g, o);
  CHECK(fine.stats.coarsen == 1);
  CHECK(fine.stats.surface_level == Approx(fine.stats.offset));
  o.coarsen = 3;
  const SplatProxy p = splat_proxy(g, o);
  CHECK(p.stats.coarsen == 3);
  CHECK(p.stats.surface_level > 0.2 * p.stats.step);  // above both meshers' snaps
  // The core is the fine grid's, the surface around it exactly: no contact (exact), so each core
  // component is wholly inside or outside, and its vertices (every 20th, by winding number) inside.
  CHECK(p.core.V.rows() == fine.core.V.rows());
  CHECK(check_mesh(p.surface).is_closed_outward_manifold());
  Eigen::MatrixX3d some(p.core.V.rows() / 20, 3);
  for (Eigen::Index i = 0; i < some.rows(); ++i) some.row(i) = p.core.V.row(20 * i);
  CHECK(winding_numbers(p.surface, some).minCoeff() > 0.5);
  CHECK(cage_faces_meeting_input(p.surface, p.core).empty());
  CHECK(winding_numbers(p.surface, p.centres).minCoeff() > 0.5);
  CHECK(p.surface.V.rows() < fine.surface.V.rows() / 4);
  // A budget: the smallest factor whose surface fits it.
  o.coarsen = 0;
  o.max_vertices = fine.surface.V.rows() / 6;
  const SplatProxy b = splat_proxy(g, o);
  CHECK(b.stats.vertex_budget == o.max_vertices);
  REQUIRE(b.stats.coarsen >= 2);
  CHECK(b.stats.surface_vertices <= static_cast<std::size_t>(o.max_vertices));
  SplatProxyOptions one_less = o;
  one_less.coarsen = b.stats.coarsen - 1;
  CHECK(splat_proxy(g, one_less).surface.V.rows() > o.max_vertices);
  // No budget: the fine grid.
  o.max_vertices = 0;
  CHECK(splat_proxy(g, o).stats.coarsen == 1);
}

TEST_CASE("the default cage of a capture simplifies a coarsened surface and keeps every guarantee on the fine union",
          "[splat][cage][coarsen]") {
  const Gaussians g = flat_capture(small_flat_capture());
  SplatCageOptions o;
  o.cage.simplify.target_vertices = 100;
  o.cage.verify = true;
  o.keep_proxy = true;
  const SplatCage c = build_splat_cage(g, o);
  INFO(c.simplify.stop_reason);
  CHECK(c.splat_proxy.vertex_budget == auto_splat_budget(100));
  CHECK(c.splat_proxy.coarsen > 1);
  CHECK(c.splat_proxy.surface_vertices <= static_cast<std::size_t>(auto_splat_budget(100)));
  CHECK(c.cage.V.rows() == 100);
  REQUIRE(c.verification);
  CHECK(c.ok());  // against the fine union (the core), not the coarse surface
  CHECK(c.points_outside == 0);
  // The tightening pulled it inside the coarse surface it was simplified from, toward the union.
  CHECK(mesh_volume(c.cage) < mesh_volume(c.splat_proxy_surface));
  // Near the content: the cage's farthest point from the fine grown union is within 15 % of its
  // diagonal.
  SplatProxyOptions open;
  open.closing = 0;
  const Mesh grown = splat_proxy(g, open).surface;
  const SurfaceDistances d = surface_distances(grown, c.cage, 20000);
  CHECK(d.max_ba < 0.15 * d.diagonal);
}
