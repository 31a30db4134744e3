// Deforming Gaussians through a cage: identity, exact affine edits, outside handling, errors.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/check.h>
#include <sd/core/coords/nested.h>
#include <sd/core/image/metrics.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/rng.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>

#include "fixtures.h"

using namespace sd;

namespace {
// n Gaussians inside the unit ball (radius ≤ 0.8) plus `outside` beyond it (radius 1.5).
Gaussians scene(int n, int outside, Rng& rng) {
  Gaussians g;
  g.resize(n + outside, 3);
  for (int i = 0; i < n + outside; ++i) {
    Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    const double r = i < n ? 0.8 * std::cbrt(rng.uniform()) : 1.5;
    g.means.row(i) = (r * d.normalized()).cast<float>().transpose();
    g.rotations.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal()), static_cast<float>(rng.normal());
    for (int k = 0; k < 3; ++k) g.log_scales(i, k) = static_cast<float>(rng.uniform(-5, -3));
    for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.2 * rng.normal());
  }
  return g;
}
}  // namespace

TEST_CASE("an undeformed cage leaves every Gaussian as it was", "[splat][deform]") {
  Rng rng(5);
  const Mesh cage = test::sphere_cage(0.35);
  Gaussians g = scene(200, 0, rng);
  const Gaussians before = g;
  const DeformStats st = deform_gaussians(g, cage, cage);
  CHECK(st.inside == 200);
  CHECK(st.inverted == 0);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    // Means exactly (displacement form); rotations (as unit quaternions), log-scales and SH to
    // 1e-6 relative: each axis keeps its slot and the quaternion its sign.
    CHECK(g.means.row(i) == before.means.row(i));
    const Eigen::RowVector4f q0 = before.rotations.row(i).normalized(), q1 = g.rotations.row(i).normalized();
    CHECK((q1 - q0).norm() < 1e-6);
    CHECK((g.log_scales.row(i) - before.log_scales.row(i)).cwiseAbs().maxCoeff() <=
          1e-6 * before.log_scales.row(i).cwiseAbs().maxCoeff());
    CHECK((g.sh.row(i) - before.sh.row(i)).cwiseAbs().maxCoeff() <= 1e-6 * before.sh.row(i).cwiseAbs().maxCoeff());
  }
}

TEST_CASE("an affine cage edit moves means and covariances exactly", "[splat][deform]") {
  Rng rng(6);
  const Mesh cage = test::sphere_cage(0.35);
  Mesh target = cage;
  Eigen::Matrix3d A;
  A << 1.4, 0.3, 0.0, -0.2, 0.9, 0.25, 0.1, 0.0, 0.7;
  const Eigen::Vector3d t(0.5, -0.2, 1.0);
  target.V = (cage.V * A.transpose()).rowwise() + t.transpose();
  const Gaussians before = scene(200, 0, rng);
  const JacobianMode mode = GENERATE(JacobianMode::Exact, JacobianMode::Sampled);
  INFO((mode == JacobianMode::Exact ? "exact" : "sampled") << " Jacobian");
  Gaussians g = before;
  DeformOptions o;
  o.jacobian = mode;
  const DeformStats st = deform_gaussians(g, cage, target, o);
  CHECK(st.moved == 200);
  CHECK(st.det_min == Approx(A.determinant()).epsilon(1e-5));
  CHECK(st.det_max == Approx(A.determinant()).epsilon(1e-5));
  double disp = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d x = before.means.row(i).cast<double>().transpose();
    disp = std::max(disp, (A * x + t - x).norm());
  }
  CHECK(st.displacement_max == Approx(disp).epsilon(1e-5));
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d mu = A * before.means.row(i).cast<double>().transpose() + t;
    CHECK((g.means.row(i).cast<double>().transpose() - mu).norm() < 1e-5);
    const Eigen::Matrix3d expect = A * covariance(before, i).cast<double>() * A.transpose();
    CHECK((covariance(g, i).cast<double>() - expect).norm() <= 1e-5 * expect.norm());
  }
}

TEST_CASE("Gaussians outside the rest cage: keep, deform or drop", "[splat][deform]") {
  Rng rng(7);
  const Mesh cage = test::sphere_cage(0.35);
  Mesh target = cage;
  target.V.col(0) *= 2.0;
  const Gaussians base = scene(50, 10, rng);
  Gaussians kept = base, moved = base, dropped = base;
  DeformStats sk, sm, sd;
  DeformOptions o;
  o.jacobian = GENERATE(JacobianMode::Exact, JacobianMode::Sampled);
  o.outside = Outside::Keep;
  sk = deform_gaussians(kept, cage, target, o);
  o.outside = Outside::Deform;
  sm = deform_gaussians(moved, cage, target, o);
  o.outside = Outside::Drop;
  sd = deform_gaussians(dropped, cage, target, o);
  CHECK(sk.inside == 50);
  CHECK(sk.outside_kept == 10);
  CHECK(sm.outside_deformed == 10);
  CHECK(sd.dropped == 10);
  CHECK(dropped.size() == 50);
  for (Eigen::Index i = 50; i < 60; ++i) {
    CHECK(kept.means.row(i) == base.means.row(i));
    CHECK(moved.means(i, 0) ==
          Approx(2.0 * base.means(i, 0)).margin(1e-4));  // the map is affine: it extrapolates exactly
  }
}

TEST_CASE("deformation refuses mismatched or broken cages", "[splat][deform][errors]") {
  const Mesh cage = test::sphere_cage(0.35);
  Gaussians g;
  g.resize(1, 0);
  Mesh fewer = cage;
  fewer.V = cage.V.topRows(cage.V.rows() - 1);
  CHECK_THROWS_WITH(deform_gaussians(g, cage, fewer),
                    Catch::Contains("target has " + std::to_string(cage.V.rows() - 1) + " vertices, cage has " +
                                    std::to_string(cage.V.rows())));
  Mesh reordered = cage;
  reordered.F.row(0).swap(reordered.F.row(1));
  CHECK_THROWS_WITH(check_cage_target(cage, reordered, "cage.obj", "edit.obj"),
                    Catch::Contains("edit.obj does not have the faces"));
  Mesh open = cage;
  open.F = cage.F.topRows(cage.F.rows() - 1);
  CHECK_THROWS_WITH(deform_gaussians(g, open, open), Catch::Contains("closed, manifold"));
}

namespace {
// A smooth non-affine edit: a twist about y.
Mesh twisted(const Mesh& cage, double rate) {
  Mesh t = cage;
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    const double a = rate * cage.V(i, 1), c = std::cos(a), s = std::sin(a);
    t.V(i, 0) = c * cage.V(i, 0) - s * cage.V(i, 2);
    t.V(i, 2) = s * cage.V(i, 0) + c * cage.V(i, 2);
  }
  return t;
}
}  // namespace

TEST_CASE("the sampled Jacobian converges to the exact one", "[splat][deform]") {
  Rng rng(11);
  const Mesh cage = test::sphere_cage(0.35), target = twisted(cage, 0.8);
  const Gaussians before = scene(150, 0, rng);
  Gaussians exact = before;
  deform_gaussians(exact, cage, target);
  double previous = 1e300;
  for (double step : {0.5, 0.05, 0.005}) {
    Gaussians sampled = before;
    DeformOptions o;
    o.jacobian = JacobianMode::Sampled;
    o.axis_step = step;
    deform_gaussians(sampled, cage, target, o);
    double worst = 0;
    for (Eigen::Index i = 0; i < before.size(); ++i) {
      CHECK((sampled.means.row(i) - exact.means.row(i)).norm() < 1e-6);  // float-stored vs double weights
      const Eigen::Matrix3f a = covariance(exact, i), b = covariance(sampled, i);
      worst = std::max(worst, static_cast<double>((a - b).norm() / a.norm()));
    }
    INFO("axis step " << step << ": worst relative covariance difference " << worst);
    CHECK(worst < previous);  // central differences: error shrinks with the step
    previous = worst;
  }
  CHECK(previous < 1e-4);
}

TEST_CASE("chunked binding and a binding cache give the one-shot result", "[splat][deform]") {
  Rng rng(12);
  const Mesh cage = test::sphere_cage(0.35), target = twisted(cage, 0.6);
  const Gaussians before = scene(300, 30, rng);
  Gaussians once = before;
  const DeformStats s1 = deform_gaussians(once, cage, target);
  CHECK(s1.chunks == 1);
  const std::filesystem::path cache = std::filesystem::temp_directory_path() / "sd_test_deform.bind";
  std::filesystem::remove(cache);
  DeformOptions o;
  o.memory_limit = 37 * CageBinding::bytes_per_point(static_cast<std::size_t>(cage.V.rows()));
  o.bind_cache = cache;
  std::size_t last_progress = 0;
  o.progress = [&](std::size_t done, std::size_t total) {
    CHECK(done >= last_progress);
    CHECK(total == 330);
    last_progress = done;
  };
  for (int pass = 0; pass < 2; ++pass) {
    INFO("pass " << pass);
    Gaussians g = before;
    DeformStats st;
    last_progress = 0;
    st = deform_gaussians(g, cage, target, o);
    CHECK(st.chunks == 9);  // ceil(330 / 37)
    CHECK(st.cache_written == (pass == 0));
    CHECK(st.cache_read == (pass == 1));
    CHECK(last_progress == 330);
    CHECK(st.inside == s1.inside);
    CHECK(g.means == once.means);
    CHECK(g.rotations == once.rotations);
    CHECK(g.log_scales == once.log_scales);
    CHECK(g.sh == once.sh);
  }
  // The cache belongs to this scene and cage.
  Gaussians other = before;
  other.means(0, 0) += 0.01f;
  CHECK_THROWS_WITH(deform_gaussians(other, cage, target, o), Catch::Contains("other points"));
  Mesh moved_rest = cage;
  moved_rest.V(0, 0) += 0.01;
  Gaussians g = before;
  CHECK_THROWS_WITH(deform_gaussians(g, moved_rest, target, o), Catch::Contains("another rest cage"));
  std::filesystem::remove(cache);
}

TEST_CASE("CageDeformer binds once and deforms for many targets as the one-shot call does", "[splat][deform]") {
  Rng rng(21);
  const Mesh cage = test::sphere_cage(0.35), t1 = twisted(cage, 0.6), t2 = twisted(cage, -0.3);
  const Gaussians rest = scene(200, 40, rng);
  const Coords coords = GENERATE(Coords::Mvc, Coords::Green);
  DeformOptions one;
  one.coords = coords;
  one.outside = Outside::Drop;
  CageDeformerOptions co;
  co.coords = coords;
  co.outside = Outside::Drop;
  const std::size_t basis = static_cast<std::size_t>(cage.V.rows() + (coords == Coords::Green ? cage.F.rows() : 0));
  // Whole (in memory) and chunked (23 points a chunk, bound per deform) give the same result.
  const std::size_t limit = GENERATE(std::size_t(0), std::size_t(23));
  if (limit) co.memory_limit = one.memory_limit = limit * CageBinding::bytes_per_point(basis);
  INFO("coords " << (coords == Coords::Green ? "green" : "mvc") << ", chunk limit " << limit);
  CageDeformer d(cage, co);
  const BindStats& b = d.bind(rest);
  CHECK(b.gaussians == 240);
  CHECK(b.chunked == (limit != 0));
  for (const Mesh* target : {&t1, &t2, &t1}) {
    Gaussians expect = rest, got = rest;
    const DeformStats se = deform_gaussians(expect, cage, *target, one);
    const DeformStats sg = d.deform(*target, got);
    CHECK(sg.chunks == (limit ? 11u : 1u));  // ceil(240 / 23)
    CHECK(sg.dropped == 40);
    CHECK(sg.moved == se.moved);
    CHECK(sg.det_min == se.det_min);
    CHECK(got.size() == 200);
    CHECK(got.means == expect.means);
    CHECK(got.rotations == expect.rotations);
    CHECK(got.log_scales == expect.log_scales);
    CHECK(got.sh == expect.sh);
  }
  // Only the bound scene, at rest, can be deformed.
  Gaussians moved = rest;
  moved.means(3, 1) += 0.001f;
  CHECK_THROWS_WITH(d.deform(t1, moved), Catch::Contains("not the one bound"));
  Gaussians fewer = rest;
  std::vector<bool> first(240, false);
  std::fill(first.begin(), first.begin() + 100, true);
  fewer.filter(first);
  CHECK_THROWS_WITH(d.deform(t1, fewer), Catch::Contains("100 Gaussians, 240 bound"));
  Mesh wrong = t1;
  wrong.F.row(0) = wrong.F.row(0).reverse().eval();
  CHECK_THROWS_WITH(d.deform(wrong, moved, "edit.obj"), Catch::Contains("edit.obj does not have the faces of cage"));
}

TEST_CASE("CageDeformer saves its binding and a new one reads it; its errors name the cages", "[splat][deform]") {
  Rng rng(22);
  const Mesh cage = test::sphere_cage(0.35), target = twisted(cage, 0.5);
  const Gaussians rest = scene(120, 10, rng);
  test::TempDir dir;
  const std::filesystem::path cache = dir.path() / "scene.bind";
  CageDeformer d(cage);
  CHECK_THROWS_WITH(d.save(cache), Catch::Contains("no binding held"));
  Gaussians g0 = rest;
  CHECK_THROWS_WITH(d.deform(target, g0), Catch::Contains("bind a scene first"));
  d.bind(rest);
  d.save(cache);
  CageDeformerOptions co;
  co.bind_cache = cache;
  CageDeformer e(cage, co);
  CHECK(e.bind(rest).cache_read);
  Gaussians a = rest, b = rest;
  d.deform(target, a);
  const DeformStats sb = e.deform(target, b);
  CHECK(sb.cache_read);
  CHECK(a.means == b.means);
  CHECK(a.rotations == b.rotations);
  // A cache made for another scene is refused at bind time.
  Gaussians other = rest;
  other.means(0, 2) += 0.01f;
  CageDeformer f(cage, co);
  CHECK_THROWS_WITH(f.bind(other), Catch::Contains("other points"));
  // Construction checks the rest cage once, naming it; Green refuses extrapolation.
  Mesh open = cage;
  open.F.conservativeResize(open.F.rows() - 1, 3);
  CageDeformerOptions named;
  named.cage_name = "rest.obj";
  CHECK_THROWS_WITH(CageDeformer(open, named), Catch::Contains("rest.obj") && Catch::Contains("closed, manifold"));
  CageDeformerOptions green;
  green.coords = Coords::Green;
  green.outside = Outside::Deform;
  CHECK_THROWS_WITH(CageDeformer(cage, green), Catch::Contains("inside the cage only"));
  Mesh fewer;
  fewer.V = cage.V.topRows(cage.V.rows() - 1);
  fewer.F = cage.F;
  CHECK_THROWS_WITH(d.check_target(fewer, "edit.obj"),
                    Catch::Contains("edit.obj has " + std::to_string(cage.V.rows() - 1) + " vertices, cage has"));
}

TEST_CASE("a rigidly rotated cage renders, from the rotated camera, the original image (SH rotated)",
          "[splat][deform]") {
  test::RandomSceneOptions so;
  so.count = 3000;
  so.sh_degree = 3;
  so.spread = 0.45;
  so.seed = 17;
  Gaussians g = test::random_scene(so);
  // Strong view-dependent colour so an unrotated SH would show.
  Rng rng(3);
  for (Eigen::Index i = 0; i < g.size(); ++i)
    for (Eigen::Index k = 3; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.25 * rng.normal());
  const Eigen::Vector3d c(0, 0, 5);
  const Mesh cage = mesh_implicit([&](const Eigen::Vector3d& p) { return (p - c).norm() - 7.0; }, c.array() - 8.0,
                                  c.array() + 8.0, 1.6);
  const Eigen::Matrix3d Q =
      Eigen::AngleAxisd(35 * M_PI / 180, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  Mesh target = cage;
  target.V = ((cage.V.rowwise() - c.transpose()) * Q.transpose()).rowwise() + c.transpose();
  Gaussians moved = g;
  const DeformStats st = deform_gaussians(moved, cage, target);
  REQUIRE(st.inside == static_cast<std::size_t>(g.size()));
  const Camera cam = test::front_camera(160, 120, 150);
  Camera turned = cam;
  turned.set_pose(Q * (cam.centre() - c) + c, Q * cam.camera_to_world());
  Rasterizer rasterizer;
  RasterOptions ro;
  ro.background = {0.2f, 0.3f, 0.4f};
  RenderResult a, b, u;
  rasterizer.render(g, cam, ro, a);
  rasterizer.render(moved, turned, ro, b);
  const double rotated = psnr(a.rgb_image(), b.rgb_image());
  // The same geometry with the SH left unrotated: the highlights stay behind.
  Gaussians unrotated = moved;
  unrotated.sh.rightCols(g.sh.cols() - 3) = g.sh.rightCols(g.sh.cols() - 3);
  rasterizer.render(unrotated, turned, ro, u);
  const double stale = psnr(a.rgb_image(), u.rgb_image());
  INFO("PSNR with SH rotated " << rotated << " dB, with SH left as it was " << stale << " dB");
  CHECK(rotated >= 40);
  CHECK(stale < rotated - 10);
}

TEST_CASE("Green coordinates move Gaussians exactly under a similarity and keep shape under stretch",
          "[splat][deform][green]") {
  Rng rng(41);
  const Mesh cage = test::sphere_cage(0.35);
  const Gaussians before = scene(150, 0, rng);
  const double lambda = 1.3;
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 0.5, -0.2).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(-0.4, 0.2, 0.9);
  Mesh target = cage;
  target.V = (lambda * cage.V * Q.transpose()).rowwise() + t.transpose();
  const JacobianMode mode = GENERATE(JacobianMode::Exact, JacobianMode::Sampled);
  INFO((mode == JacobianMode::Exact ? "exact" : "sampled") << " Jacobian");
  DeformOptions o;
  o.coords = Coords::Green;
  o.jacobian = mode;
  Gaussians g = before;
  const DeformStats st = deform_gaussians(g, cage, target, o);
  CHECK(st.inside == 150);
  CHECK(st.det_min == Approx(lambda * lambda * lambda).epsilon(1e-4));
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d mu = lambda * Q * before.means.row(i).cast<double>().transpose() + t;
    CHECK((g.means.row(i).cast<double>().transpose() - mu).norm() < 1e-5);
    const Eigen::Matrix3d expect = lambda * lambda * Q * covariance(before, i).cast<double>() * Q.transpose();
    CHECK((covariance(g, i).cast<double>() - expect).norm() <= 1e-4 * expect.norm());
  }
  // An unchanged cage leaves everything in place.
  Gaussians same = before;
  deform_gaussians(same, cage, cage, o);
  CHECK((same.means - before.means).cwiseAbs().maxCoeff() < 1e-6);
}

TEST_CASE("Green coordinates: a stretch keeps details conformal where mean value coordinates shear them",
          "[splat][deform][green]") {
  Rng rng(42);
  const Mesh cage = test::sphere_cage(0.35);
  Mesh target = cage;
  target.V.col(1) *= 1.8;  // stretch along y
  Gaussians before = scene(150, 0, rng);
  before.log_scales.col(1) = before.log_scales.col(0);  // isotropic: Σ' = σ² J Jᵀ shows J's singular values
  before.log_scales.col(2) = before.log_scales.col(0);
  Gaussians mvc = before, green = before;
  deform_gaussians(mvc, cage, target);
  DeformOptions o;
  o.coords = Coords::Green;
  deform_gaussians(green, cage, target, o);
  // Anisotropy of the local map: MVC reproduces the affine stretch (singular values 1.8, 1, 1);
  // Green coordinates are quasi-conformal, so the local map's singular values stay closer together.
  auto anisotropy = [&](const Gaussians& g) {
    double sum = 0;
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      const Eigen::Matrix3d a = covariance(before, i).cast<double>(), b = covariance(g, i).cast<double>();
      // a = σ² I, so the eigenvalues of a⁻¹b are J's squared singular values: sqrt(max/min) = cond J.
      const Eigen::Matrix3d m = a.inverse() * b;
      const Eigen::Vector3cd ev = m.eigenvalues();
      double hi = 0, lo = 1e300;
      for (int k = 0; k < 3; ++k) hi = std::max(hi, ev(k).real()), lo = std::min(lo, ev(k).real());
      sum += std::sqrt(hi / lo);
    }
    return sum / static_cast<double>(g.size());
  };
  const double am = anisotropy(mvc), ag = anisotropy(green);
  INFO("mean anisotropy of the local map: MVC " << am << ", Green " << ag);
  CHECK(am == Approx(1.8).epsilon(1e-3));
  CHECK(ag < am - 0.2);
  o.outside = Outside::Deform;
  Gaussians g = before;
  CHECK_THROWS_WITH(deform_gaussians(g, cage, target, o), Catch::Contains("inside the cage only"));
}

TEST_CASE("CageDeformer adopts a nested edit's binding: its deform is the edit's forward map", "[splat][deform]") {
  Rng rng(8);
  Mesh inner = test::sphere_cage(0.35);
  inner.V *= 0.5;
  const Mesh outer = box_mesh(Eigen::Vector3d::Constant(-2), Eigen::Vector3d::Constant(2));
  Eigen::MatrixX3d target = inner.V;
  target.rowwise() += Eigen::RowVector3d(0.12, -0.05, 0.08);
  const Gaussians rest = scene(200, 40, rng);  // inside the inner cage, in the shell, and at 1.5
  NestedCageOptions no;
  no.mode = NestedMode::Continuous;
  const NestedCageMap rest_map(inner, inner.V, outer, no), map(inner, target, outer, no);
  CageDeformer d(inner);
  d.adopt(rest, rest_map.bind(rest.means.cast<double>()));
  REQUIRE(d.binding());
  Mesh t = inner;
  t.V = target;
  Gaussians got = rest;
  const DeformStats st = d.deform(t, got);
  CHECK(st.moved == 240);  // every one is inside the outer cage: the inner part and the shell move
  int in_part = 0;
  for (Eigen::Index i = 0; i < rest.size(); ++i) {
    const Eigen::Vector3d x = rest.means.row(i).cast<double>().transpose();
    in_part += map.region(x) == NestedCageMap::Region::Inner;
    INFO("Gaussian " << i);
    CHECK((got.means.row(i).cast<double>().transpose() - map.forward(x)).norm() < 1e-5);
  }
  CHECK(in_part > 10);
  CHECK(in_part < 200);
  // A binding of other points, or over another basis, is refused.
  Gaussians fewer = rest;
  fewer.resize(10, 3);
  CHECK_THROWS_WITH(d.adopt(rest, rest_map.bind(fewer.means.cast<double>())), Catch::Contains("10 points"));
  CageDeformer other(outer);
  CHECK_THROWS_WITH(other.adopt(rest, rest_map.bind(rest.means.cast<double>())),
                    Catch::Contains("a cage of 8 vertices"));
}

TEST_CASE("the grid binding deforms as the exact one within its tolerance: MVC and Green, outside keep/drop/deform",
          "[splat][deform][grid]") {
  Rng rng(21);
  const Gaussians rest = scene(6000, 300, rng);
  const Mesh cage = test::sphere_cage(0.3);
  // ±29° at the poles: the size of the binding's probe twists (±30°), for which the tolerance holds.
  const Mesh target = twisted(cage, 0.5);
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  for (const Coords coords : {Coords::Mvc, Coords::Green})
    for (const Outside outside : {Outside::Keep, Outside::Drop, Outside::Deform}) {
      if (coords == Coords::Green && outside == Outside::Deform) continue;
      INFO("coords " << static_cast<int>(coords) << ", outside " << static_cast<int>(outside));
      DeformOptions o;
      o.coords = coords;
      o.outside = outside;
      Gaussians exact = rest, grid = rest;
      const DeformStats se = deform_gaussians(exact, cage, target, o);
      o.binding = BindingKind::Grid;
      o.grid.cells = 40;
      o.grid.max_node_share = 1e9;  // a small test scene: the grid even where exact would be cheaper
      const DeformStats sg = deform_gaussians(grid, cage, target, o);
      REQUIRE(sg.grid);
      INFO("interpolated " << sg.grid_stats.points_interpolated << ", exact " << sg.grid_stats.points_exact);
      CHECK(sg.grid_stats.points_interpolated > 2000);
      CHECK(sg.inside == se.inside);
      CHECK(sg.dropped == se.dropped);
      REQUIRE(grid.size() == exact.size());
      double worst_pos = 0, worst_cov = 0;
      for (Eigen::Index i = 0; i < grid.size(); ++i) {
        worst_pos = std::max(worst_pos, static_cast<double>((grid.means.row(i) - exact.means.row(i)).norm()) / diag);
        const Eigen::Matrix3d a = covariance(grid, i).cast<double>(), b = covariance(exact, i).cast<double>();
        worst_cov = std::max(worst_cov, (a - b).norm() / b.norm());
      }
      // Positions within (a small factor of) the tolerance; Σ' = J Σ Jᵀ within twice J's.
      CHECK(worst_pos < 3 * o.grid.position_tolerance);
      CHECK(worst_cov < 6 * o.grid.jacobian_tolerance);
    }
  // The identity, as with the exact binding: centres to the bit, the rest to rounding.
  DeformOptions o;
  o.binding = BindingKind::Grid;
  o.grid.cells = 40;
  o.grid.max_node_share = 1e9;
  Gaussians same = rest;
  deform_gaussians(same, cage, cage, o);
  CHECK(same.means == rest.means);
  for (Eigen::Index i = 0; i < rest.size(); ++i) {
    const Eigen::RowVector4f q0 = rest.rotations.row(i).normalized(), q1 = same.rotations.row(i).normalized();
    CHECK((q1 - q0).norm() < 1e-6);
    CHECK((same.sh.row(i) - rest.sh.row(i)).cwiseAbs().maxCoeff() <= 1e-6 * rest.sh.row(i).cwiseAbs().maxCoeff());
  }
}

TEST_CASE("a drag re-deforms through the moved vertices only and equals a full deform: MVC and Green",
          "[splat][deform][grid]") {
  Rng rng(23);
  const Gaussians rest = scene(6000, 300, rng);
  const Mesh cage = test::sphere_cage(0.3);
  const Mesh first = twisted(cage, 0.3);
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  for (const Coords coords : {Coords::Mvc, Coords::Green}) {
    INFO("coords " << static_cast<int>(coords));
    CageDeformerOptions o;
    o.coords = coords;
    o.binding = BindingKind::Grid;
    o.grid.cells = 40;
    o.grid.max_node_share = 1e9;
    CageDeformer d(cage, o);
    REQUIRE(d.bind(rest).grid);
    Gaussians out;
    CHECK_THROWS_WITH(d.update({0}, Eigen::MatrixX3d::Zero(1, 3), rest, out),
                      Catch::Contains("deform to a target first"));
    const Gaussians untouched = rest;
    const DeformStats s0 = d.deform(first, rest, out);
    CHECK_FALSE(s0.incremental);
    CHECK(rest.means == untouched.means);
    CHECK(rest.sh == untouched.sh);
    CHECK(s0.rows_changed == static_cast<std::size_t>(cage.V.rows() + (coords == Coords::Green ? cage.F.rows() : 0)));
    // Twenty drags of three vertices each, then one with no move at all.
    Mesh now = first;
    for (int drag = 0; drag < 20; ++drag) {
      std::vector<int> moved;
      Eigen::MatrixX3d to(3, 3);
      for (int k = 0; k < 3; ++k) {
        moved.push_back(static_cast<int>((7 * drag + 5 * k) % cage.V.rows()));
        to.row(k) = now.V.row(moved.back()) + 0.01 * Eigen::RowVector3d(rng.normal(), rng.normal(), rng.normal());
        now.V.row(moved.back()) = to.row(k);
      }
      const DeformStats st = d.update(moved, to, rest, out);
      CHECK(st.incremental);
      CHECK(st.rows_changed >= 3);
      CHECK(st.rows_changed <= (coords == Coords::Green ? 3 + 3 * 8 : 3));  // + the moved vertices' faces
    }
    CHECK(d.last_target().V == now.V);
    // A fresh deformer's full deform of the final cage: the same scene to rounding.
    CageDeformer fresh(cage, o);
    fresh.bind(rest);
    Gaussians full = rest;
    fresh.deform(now, full);
    REQUIRE(full.size() == out.size());
    double worst_pos = 0, worst_cov = 0, worst_sh = 0;
    for (Eigen::Index i = 0; i < out.size(); ++i) {
      worst_pos = std::max(worst_pos, static_cast<double>((out.means.row(i) - full.means.row(i)).norm()) / diag);
      const Eigen::Matrix3d a = covariance(out, i).cast<double>(), b = covariance(full, i).cast<double>();
      worst_cov = std::max(worst_cov, (a - b).norm() / b.norm());
      worst_sh = std::max(worst_sh, static_cast<double>((out.sh.row(i) - full.sh.row(i)).cwiseAbs().maxCoeff()));
    }
    CHECK(worst_pos < 1e-6);
    CHECK(worst_cov < 1e-5);
    CHECK(worst_sh < 1e-5);
    const DeformStats none = d.deform(now, rest, out);
    CHECK(none.rows_changed == 0);
    CHECK(none.incremental);
    CHECK_THROWS_WITH(d.update({100000}, Eigen::MatrixX3d::Zero(1, 3), rest, out), Catch::Contains("vertex 100000"));
    // A scene too small for its grid whose exact binding exceeds the memory limit: bound exactly in
    // chunks, as with BindingKind::Exact.
    CageDeformerOptions small = o;
    small.grid.max_node_share = 0.5;
    small.memory_limit = 200000;
    CageDeformer chunked(cage, small);
    const BindStats& bs = chunked.bind(rest);
    CHECK_FALSE(bs.grid);
    CHECK(bs.chunked);
    Gaussians by_chunks = rest, by_exact = rest;
    chunked.deform(now, by_chunks);
    CageDeformerOptions ex = small;
    ex.binding = BindingKind::Exact;
    CageDeformer plain(cage, ex);
    plain.bind(rest);
    plain.deform(now, by_exact);
    CHECK(by_chunks.means == by_exact.means);
    CHECK_THROWS_WITH(d.update({1, 2}, Eigen::MatrixX3d::Zero(1, 3), rest, out), Catch::Contains("1 positions"));
  }
}

TEST_CASE("grid binding at one million Gaussians matches the exact binding", "[splat][deform][grid][slow]") {
  // A procedural scene at the scale the grid is for: a twist and a bend through both bindings.
  // Centres within the position tolerance, covariances within the Jacobian tolerance's
  // consequence, renders of the two results at least 50 dB apart. (The ball fills half its box: 64
  // cells a side, where a capture's surfaces take the default 192 within the node share.)
  Rng rng(37);
  const Gaussians rest = scene(1000000, 0, rng);
  const Mesh cage = test::sphere_cage(0.5);
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  Mesh bend = cage;
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) bend.V(i, 1) += 0.3 * cage.V(i, 0) * cage.V(i, 0);
  CageDeformerOptions eo, go;
  go.binding = BindingKind::Grid;
  go.grid.cells = 64;
  CageDeformer exact(cage, eo), grid(cage, go);
  exact.bind(rest);
  const BindStats& bs = grid.bind(rest);
  REQUIRE(bs.grid);
  INFO("interpolated " << bs.grid_stats.points_interpolated << ", exact " << bs.grid_stats.points_exact);
  CHECK(bs.grid_stats.points_interpolated > 900000);
  CHECK(bs.bytes < exact.bind_stats().bytes / 4);
  OrbitOptions oo;
  oo.count = 4;
  oo.width = oo.height = 256;
  const std::vector<Camera> cams = orbit_cameras(rest.means, oo);
  Rasterizer rasterizer;
  const Mesh twist = twisted(cage, 0.5);
  for (const Mesh* target : {&twist, static_cast<const Mesh*>(&bend)}) {
    Gaussians a = rest, b = rest;
    exact.deform(*target, a);
    grid.deform(*target, b);
    double worst_pos = 0, worst_cov = 0;
    for (Eigen::Index i = 0; i < a.size(); ++i) {
      worst_pos = std::max(worst_pos, static_cast<double>((a.means.row(i) - b.means.row(i)).norm()) / diag);
      const Eigen::Matrix3d ca = covariance(a, i).cast<double>(), cb = covariance(b, i).cast<double>();
      worst_cov = std::max(worst_cov, (ca - cb).norm() / ca.norm());
    }
    double worst_psnr = 1e9;
    RenderResult ra, rb;
    for (const Camera& cam : cams) {
      rasterizer.render(a, cam, RasterOptions{}, ra);
      rasterizer.render(b, cam, RasterOptions{}, rb);
      worst_psnr = std::min(worst_psnr, psnr(rb.rgb_image(), ra.rgb_image()));
    }
    INFO("centres within " << worst_pos << " of the diagonal, covariances " << worst_cov << ", renders " << worst_psnr
                           << " dB");
    CHECK(worst_pos <= go.grid.position_tolerance);
    CHECK(worst_cov <= 6 * go.grid.jacobian_tolerance);
    CHECK(worst_psnr >= 50);
  }
}

TEST_CASE("deforming rest into a kept scene equals deforming a copy in place: keep, drop, deform",
          "[splat][deform][grid]") {
  // CageDeformer::deform(target, rest, out) reads rest and writes out (no copy first) once out has
  // rest's shape: the same bits as a copy deformed in place, outside Gaussians kept, dropped or
  // deformed; extras and opacities carried.
  Rng rng(29);
  Gaussians rest = scene(4000, 200, rng);
  rest.extras.push_back({"f_extra", PlyType::Float32, std::vector<double>(static_cast<std::size_t>(rest.size()), 0.5)});
  for (Eigen::Index i = 0; i < rest.size(); ++i) rest.opacity_logits(i) = static_cast<float>(rng.normal());
  const Mesh cage = test::sphere_cage(0.3);
  const Mesh target = twisted(cage, 0.4), other = twisted(cage, -0.2);
  for (const Outside outside : {Outside::Keep, Outside::Drop, Outside::Deform}) {
    INFO("outside " << static_cast<int>(outside));
    CageDeformerOptions o;
    o.binding = BindingKind::Grid;
    o.grid.cells = 40;
    o.grid.max_node_share = 1e9;
    o.outside = outside;
    CageDeformer d(cage, o);
    REQUIRE(d.bind(rest).grid);
    Gaussians out = rest;
    d.deform(other, rest, out);                // out now holds another deformation, of rest's shape
    if (outside == Outside::Drop) out = rest;  // (a dropped result is smaller: back to rest's shape)
    out.opacity_logits.setZero();              // what the transport does not write must come from rest
    out.extras.clear();
    const DeformStats into = d.deform(target, rest, out);
    Gaussians copy = rest;
    const DeformStats in_place = d.deform(target, copy);
    CHECK(into.dropped == in_place.dropped);
    CHECK((outside != Outside::Drop || into.dropped == 200));
    REQUIRE(out.size() == copy.size());
    CHECK(out.means == copy.means);
    CHECK(out.rotations == copy.rotations);
    CHECK(out.log_scales == copy.log_scales);
    CHECK(out.sh == copy.sh);
    CHECK(out.opacity_logits == copy.opacity_logits);
    REQUIRE(out.extras.size() == 1);
    CHECK(out.extras[0].values == copy.extras[0].values);
  }
}
