// The boundary term of the cage fit: the signed distance transform against brute force, rim
// points on the render's outline, and BoundaryCost's Jacobians against Ceres' gradient checker.
// clang-format off
#include "ceres_catch.h"  // first: it drops glog's CHECK macros before Catch defines its own
#include <catch2/catch.hpp>
// clang-format on

#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/optim/boundary.h>
#include <sd/optim/silhouette_fit.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

#include "fixtures.h"

using namespace sd;

namespace {

// Brute force: the distance from pixel p to the nearest pixel of the other side, minus ½, signed.
double brute_signed(const std::vector<float>& m, int w, int h, int x, int y) {
  auto in = [&](int px, int py) {
    return px >= 0 && py >= 0 && px < w && py < h && m[static_cast<std::size_t>(py) * w + px] >= 0.5f;
  };
  const bool self = in(x, y);
  double best = std::numeric_limits<double>::infinity();
  for (int qy = -30; qy < h + 30; ++qy)
    for (int qx = -30; qx < w + 30; ++qx)
      if (in(qx, qy) != self) best = std::min(best, std::hypot(qx - x, qy - y));
  return self ? -(best - 0.5) : best - 0.5;
}

}  // namespace

TEST_CASE("boundary: the signed distance transform is exact", "[optim][boundary]") {
  Rng rng(5);
  const int w = 23, h = 17;
  std::vector<float> m(static_cast<std::size_t>(w) * h, 0.0f);
  // Two discs and a random speckle: several components, holes, pixels on the image edge.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool disc = std::hypot(x - 7, y - 8) < 5.5 || std::hypot(x - 19, y - 4) < 3.2;
      m[static_cast<std::size_t>(y) * w + x] = disc != (rng.uniform(0, 1) < 0.05) ? 0.8f : 0.1f;
    }
  const DistanceField f = signed_distance(m, w, h, 3);
  REQUIRE(f.values.size() == static_cast<std::size_t>(w + 6) * (h + 6));
  for (int y = -3; y < h + 3; ++y)
    for (int x = -3; x < w + 3; ++x) {
      INFO("pixel " << x << ", " << y);
      CHECK(f.at(x, y) == Approx(brute_signed(m, w, h, x, y)).margin(1e-12));
    }
  CHECK_THROWS_AS(signed_distance(m, w + 1, h, 0), InvalidInput);
}

namespace {
struct Scene {
  Gaussians g;
  Mesh cage;
  Camera cam;
  Scene() {
    test::RandomSceneOptions o;
    o.count = 200;
    o.sh_degree = 0;
    o.spread = 0.08;
    o.depth_lo = 3.6, o.depth_hi = 4.4;
    o.log_scale_mean = -2.3, o.log_scale_sd = 0.2;
    o.seed = 21;
    g = test::random_scene(o);
    cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
    cam = test::front_camera(48, 40, 60);
  }
};
}  // namespace

TEST_CASE("boundary: rim points lie on the render's outline, each Gaussian once", "[optim][boundary]") {
  const Scene s;
  SilhouetteScene scene(s.g, s.cage, {s.cam});
  const std::vector<float> alpha = scene.alpha_image(s.cage.V, 0);
  const DistanceField f = signed_distance(alpha, s.cam.width, s.cam.height, 4);
  const std::vector<RimPoint> rim = rim_points(s.g, scene.binding(), s.cam, f, 4.0);
  REQUIRE(rim.size() >= 10);
  for (std::size_t k = 0; k < rim.size(); ++k) {
    if (k) CHECK(rim[k].gaussian > rim[k - 1].gaussian);
    const Eigen::Vector2d p = s.cam.project(s.g.means.row(rim[k].gaussian).transpose().cast<double>());
    // Within reach of an outline pixel (distance ½ inside) and the offset the field's value there.
    CHECK(std::abs(rim[k].offset) <= 4.0 + 1.5);
    const int px = static_cast<int>(std::lround(p.x())), py = static_cast<int>(std::lround(p.y()));
    CHECK(std::abs(rim[k].offset - f.at(px, py)) <= 1.0);
  }
  // Gaussians outside the rest cage are not rim points: the cage does not move them.
  Mesh small = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(0, 1, 5));
  SilhouetteScene half(s.g, small, {s.cam});
  for (const RimPoint& r : rim_points(s.g, half.binding(), s.cam, f, 4.0))
    CHECK(half.binding().inside(r.gaussian) >= 0.5f);
}

TEST_CASE("boundary: the cost's Jacobians pass the gradient checker, and the render scores zero",
          "[optim][boundary][ceres]") {
  const Scene s;
  SilhouetteScene scene(s.g, s.cage, {s.cam});
  const std::vector<float> alpha = scene.alpha_image(s.cage.V, 0);
  const DistanceField rf = signed_distance(alpha, s.cam.width, s.cam.height, 6);
  const std::vector<RimPoint> rim = rim_points(s.g, scene.binding(), s.cam, rf, 4.0);
  REQUIRE(rim.size() >= 10);
  // The mask: the render of a cage moved and stretched, so the points sit off its outline.
  Mesh moved = s.cage;
  moved.V.col(0) = moved.V.col(0) * 1.15 + Eigen::VectorXd::Constant(moved.V.rows(), 0.07);
  const std::vector<float> target = scene.alpha_image(moved.V, 0);
  for (double huber : {0.0, 1.0}) {
    BoundaryCost cost(scene, 0, rim, signed_distance(target, s.cam.width, s.cam.height, 6), 0.7, huber);
    const Eigen::Index V = s.cage.V.rows();
    Rng rng(8);
    for (int trial = 0; trial < 3; ++trial) {
      Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = s.cage.V;
      for (Eigen::Index j = 0; j < V; ++j)
        for (int a = 0; a < 3; ++a) P(j, a) += rng.uniform(-0.05, 0.05);
      std::vector<const double*> params;
      for (Eigen::Index j = 0; j < V; ++j) params.push_back(P.row(j).data());
      // The checker differentiates by Ridders' extrapolation from a first step of 1 % of each
      // coordinate (a few pixels here), which assumes more smoothness than a bicubic of a
      // distance field has (C¹ across pixel cells); a first step of 10⁻⁵ stays within a cell.
      ceres::NumericDiffOptions nd;
      nd.ridders_relative_initial_step_size = 1e-5;
      const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
      ceres::GradientChecker checker(&cost, no_manifolds, nd);
      ceres::GradientChecker::ProbeResults results;
      checker.Probe(params.data(), 1e-7, &results);
      double worst = 0, scale = 0;
      for (std::size_t b = 0; b < results.jacobians.size(); ++b) {
        const double e = (results.jacobians[b] - results.numeric_jacobians[b]).cwiseAbs().maxCoeff();
        worst = std::max(worst, e);
        scale = std::max(scale, results.numeric_jacobians[b].cwiseAbs().maxCoeff());
      }
      INFO("huber " << huber << ", trial " << trial << ": worst " << worst << " of " << scale);
      CHECK(scale > 1e-3);
      CHECK(worst <= 1e-6 * scale);
    }
  }
  // Scored against the render's own field, the rest cage's residuals are zero.
  BoundaryCost self(scene, 0, rim, rf, 1.0);
  std::vector<const double*> params;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = s.cage.V;
  for (Eigen::Index j = 0; j < P.rows(); ++j) params.push_back(P.row(j).data());
  std::vector<double> res(rim.size());
  REQUIRE(self.Evaluate(params.data(), res.data(), nullptr));
  for (double r : res) CHECK(std::abs(r) < 1e-12);
}

TEST_CASE("boundary: the true cage of translated masks scores far below the rest cage", "[optim][boundary][ceres]") {
  const Scene s;
  std::vector<Camera> views;
  const Eigen::Vector3d centre(0, 0, 4);
  for (double deg : {0.0, 50.0, -60.0, 90.0}) {
    Camera c = s.cam;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    c.set_pose(centre - R * Eigen::Vector3d(0, 0, 4), R);
    views.push_back(c);
  }
  SilhouetteScene scene(s.g, s.cage, views);
  Mesh truth = s.cage;
  truth.V.rowwise() += Eigen::RowVector3d(0.12, -0.08, 0.1);  // several pixels in every view
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = s.cage.V;
  std::vector<double*> blocks;
  for (Eigen::Index j = 0; j < P.rows(); ++j) blocks.push_back(P.row(j).data());
  ceres::Problem problem;
  const Gaussians rest = scene.deformed(s.cage.V);
  for (std::size_t v = 0; v < views.size(); ++v) {
    const int w = views[v].width, h = views[v].height;
    const std::vector<RimPoint> rim =
        rim_points(rest, scene.binding(), views[v], signed_distance(scene.alpha_image(s.cage.V, int(v)), w, h, 12));
    REQUIRE(rim.size() >= 10);
    problem.AddResidualBlock(
        new BoundaryCost(scene, int(v), rim, signed_distance(scene.alpha_image(truth.V, int(v)), w, h, 12)), nullptr,
        blocks);
  }
  double at_rest = 0, at_truth = 0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &at_rest, nullptr, nullptr, nullptr);
  for (Eigen::Index j = 0; j < P.rows(); ++j) P.row(j) = truth.V.row(j);
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &at_truth, nullptr, nullptr, nullptr);
  INFO("cost at rest " << at_rest << ", at the truth " << at_truth);
  CHECK(at_rest > 20 * at_truth);
}

TEST_CASE("inversion: the penalty is zero at rest, grows as the cage flattens, and its Jacobians pass the checker",
          "[optim][inversion][ceres]") {
  const Scene s;
  SilhouetteScene scene(s.g, s.cage, {s.cam});
  std::vector<std::uint32_t> samples;
  for (std::uint32_t i = 0; i < s.g.size(); i += 7) samples.push_back(i);
  InversionCost cost(scene, samples, 2.0, 0.2);
  const Eigen::Index V = s.cage.V.rows();
  auto evaluate = [&](const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& P) {
    std::vector<const double*> params;
    for (Eigen::Index j = 0; j < V; ++j) params.push_back(P.row(j).data());
    std::vector<double> r(samples.size());
    REQUIRE(cost.Evaluate(params.data(), r.data(), nullptr));
    double sum = 0;
    for (double x : r) sum += x * x;
    return sum;
  };
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = s.cage.V;
  CHECK(evaluate(P) == 0.0);
  CHECK(scene.det_range(s.cage.V).first == Approx(1.0).epsilon(1e-4));
  // Squashed along z about the box's centre: det J = the squash factor everywhere (mean value
  // coordinates reproduce linear maps), so 0.5 costs nothing, 0.1 the same for every sample.
  auto squash = [&](double f) {
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> Q = s.cage.V;
    Q.col(2) = (Q.col(2).array() - 4.0) * f + 4.0;
    return Q;
  };
  CHECK(evaluate(squash(0.5)) == 0.0);
  const double flat = evaluate(squash(0.1));
  CHECK(flat == Approx(double(samples.size()) * 2.0 * 0.1 * 0.1).epsilon(1e-3));
  const auto range = scene.det_range(squash(0.1));
  CHECK(range.first == Approx(0.1).epsilon(1e-3));
  CHECK(range.second == Approx(0.1).epsilon(1e-3));
  // Gradient check where the penalty is active (and varies: a random perturbation of a squash).
  Rng rng(4);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> Q = squash(0.12);
  for (Eigen::Index j = 0; j < V; ++j)
    for (int a = 0; a < 3; ++a) Q(j, a) += rng.uniform(-0.02, 0.02);
  std::vector<const double*> params;
  for (Eigen::Index j = 0; j < V; ++j) params.push_back(Q.row(j).data());
  ceres::NumericDiffOptions nd;
  nd.ridders_relative_initial_step_size = 1e-5;  // the hinge at τ is C¹ only (see the boundary test)
  const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
  ceres::GradientChecker checker(&cost, no_manifolds, nd);
  ceres::GradientChecker::ProbeResults results;
  const bool ok = checker.Probe(params.data(), 1e-7, &results);
  INFO(results.error_log);
  CHECK(ok);
}
