// Fitting a cage to silhouettes with Ceres: masks rendered from a translated cage are matched by
// Levenberg–Marquardt from the rest cage, which recovers the translation; a fit to the rest
// scene's own masks stays where it starts.
// clang-format off
#include "ceres_catch.h"  // first: it drops glog's CHECK macros before Catch defines its own
#include <catch2/catch.hpp>
// clang-format on

#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/optim/arap.h>
#include <sd/optim/cage_fit.h>
#include <sd/optim/silhouette_fit.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "costs.h"
#include "fixtures.h"

using namespace sd;

namespace {

struct Fit {
  Gaussians g;
  Mesh cage;
  std::vector<Camera> views;
  Fit() {
    test::RandomSceneOptions o;
    o.count = 120;
    o.sh_degree = 0;
    o.spread = 0.08;
    o.depth_lo = 3.6, o.depth_hi = 4.4;
    o.log_scale_mean = -1.9, o.log_scale_sd = 0.2;
    o.seed = 9;
    g = test::random_scene(o);
    cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
    const Eigen::Vector3d centre(0, 0, 4);
    for (double deg : {0.0, 40.0, -50.0}) {
      Camera c = test::front_camera(40, 36, 60);
      const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
      c.set_pose(centre - R * Eigen::Vector3d(0, 0, 4), R);
      views.push_back(c);
    }
  }
};

// The views at 4× their size (masks finer than the fit's 40 pixels).
std::vector<Camera> times_four(const std::vector<Camera>& views) {
  std::vector<Camera> out;
  for (Camera m : views) {
    m.width *= 4, m.height *= 4, m.fx *= 4, m.fy *= 4, m.cx *= 4, m.cy *= 4;
    out.push_back(m);
  }
  return out;
}

// Binary masks (α ≥ ½) of the scene deformed to cage vertices V, in every view of the scene.
std::vector<Image> binary_masks(SilhouetteScene& scene, const Eigen::MatrixX3d& V) {
  std::vector<Image> masks;
  for (std::size_t v = 0; v < scene.views().size(); ++v) {
    const std::vector<float> a = scene.alpha_image(V, static_cast<int>(v));
    Image m(scene.views()[v].width, scene.views()[v].height, 1);
    for (std::size_t p = 0; p < a.size(); ++p) m.data[p] = a[p] >= 0.5f ? 1.0f : 0.0f;
    masks.push_back(m);
  }
  return masks;
}

std::vector<std::uint32_t> all_pixels(const Camera& c) {
  std::vector<std::uint32_t> p(static_cast<std::size_t>(c.width * c.height));
  for (std::size_t k = 0; k < p.size(); ++k) p[k] = static_cast<std::uint32_t>(k);
  return p;
}

// LM on the silhouettes of every view (plus a light ARAP term) from the rest cage; returns the fit.
Eigen::MatrixX3d fit(SilhouetteScene& scene, const std::vector<std::vector<float>>& masks,
                     ceres::Solver::Summary& summary) {
  const Mesh& rest = scene.rest_cage();
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = rest.V;
  std::vector<Eigen::Vector4d> q(static_cast<std::size_t>(P.rows()), Eigen::Vector4d(1, 0, 0, 0));
  ceres::Problem problem;
  std::vector<double*> blocks;
  for (Eigen::Index j = 0; j < P.rows(); ++j) blocks.push_back(P.row(j).data());
  for (std::size_t v = 0; v < scene.views().size(); ++v)
    problem.AddResidualBlock(new SilhouetteCost(scene, static_cast<int>(v), all_pixels(scene.views()[v]), masks[v]),
                             nullptr, blocks);
  for (const ArapEdge& e : arap_edges(rest, EdgeWeights::Uniform)) {
    const Eigen::Vector3d e0 = (rest.V.row(e.i) - rest.V.row(e.j)).transpose();
    problem.AddResidualBlock(new ArapEdgeCost(e0, 1e-3 * e.weight), nullptr, P.row(e.i).data(), P.row(e.j).data(),
                             q[static_cast<std::size_t>(e.i)].data());
  }
  for (auto& qi : q) problem.SetManifold(qi.data(), new ceres::QuaternionManifold);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 50;
  so.function_tolerance = 1e-14, so.gradient_tolerance = 1e-14, so.parameter_tolerance = 1e-12;
  ceres::Solve(so, &problem, &summary);
  return P;
}

}  // namespace

TEST_CASE("silhouette cost: its Jacobians pass the gradient checker with every loss, sharpened and weighted",
          "[optim][fit][ceres]") {
  // Wide, faint Gaussians: every pixel of the view within every Gaussian's 1/255 ellipse and T
  // far from 10⁻⁴, so α is a smooth function of the vertices that differences can follow (in a
  // scene of small splats a step moves ellipses' edges across pixels: α jumps by 1/255 there).
  Fit f;
  test::RandomSceneOptions so;
  so.count = 20, so.sh_degree = 0, so.spread = 0.05, so.depth_lo = 3.8, so.depth_hi = 4.2;
  so.log_scale_mean = 0.0, so.log_scale_sd = 0.05, so.seed = 4;
  f.g = test::random_scene(so);
  f.g.opacity_logits.setConstant(-1.5f);
  SilhouetteScene scene(f.g, f.cage, f.views);
  Mesh moved = f.cage;
  moved.V.rowwise() += Eigen::RowVector3d(0.08, -0.05, 0.0);
  {
    const std::vector<float> rest = scene.alpha_image(f.cage.V, 0);
    CHECK(*std::min_element(rest.begin(), rest.end()) > 0.5f);  // every pixel blends every Gaussian
    CHECK(*std::max_element(rest.begin(), rest.end()) < 0.99f);
  }
  const std::vector<float> target = scene.alpha_image(moved.V, 0);
  const std::vector<std::uint32_t> pixels = all_pixels(f.views[0]);
  std::vector<float> mask, weights;
  Rng rng(3);
  for (std::uint32_t p : pixels) {
    mask.push_back(target[p] >= 0.9f ? 1.0f : 0.0f);
    weights.push_back(static_cast<float>(rng.uniform(0.2, 3.0)));
  }
  struct Case {
    const char* name;
    double huber, sharpness, cauchy;
    bool weighted;
  };
  for (const Case& c :
       {Case{"squares", 0, 0, 0, false}, Case{"huber", 0.2, 0, 0, false}, Case{"cauchy", 0, 0, 0.2, false},
        Case{"sharpened, cauchy, weighted", 0, 10, 0.2, true}, Case{"sharpened, huber, weighted", 0.2, 10, 0, true}}) {
    INFO(c.name);
    SilhouetteCost cost(scene, 0, pixels, mask, 2.0, c.huber, c.sharpness, c.cauchy,
                        c.weighted ? weights : std::vector<float>{});
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = f.cage.V;
    for (Eigen::Index j = 0; j < P.rows(); ++j)
      for (int a = 0; a < 3; ++a) P(j, a) += rng.uniform(-0.03, 0.03);
    std::vector<const double*> params;
    for (Eigen::Index j = 0; j < P.rows(); ++j) params.push_back(P.row(j).data());
    // α is a float render: Ridders' extrapolation from a step of 10⁻³ of each coordinate stays
    // well above its rounding. Compared over the whole Jacobian: a wrong factor of any loss
    // shows in every pixel it touches (|α − M| reaches 0.5, past both losses' 0.2).
    ceres::NumericDiffOptions nd;
    nd.ridders_relative_initial_step_size = 1e-3;
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker checker(&cost, no_manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    checker.Probe(params.data(), 1e-7, &results);
    double diff = 0, norm = 0;
    for (std::size_t b = 0; b < results.jacobians.size(); ++b) {
      diff += (results.jacobians[b] - results.numeric_jacobians[b]).squaredNorm();
      norm += results.numeric_jacobians[b].squaredNorm();
    }
    INFO("relative difference " << std::sqrt(diff / norm) << " of " << std::sqrt(norm));
    CHECK(norm > 1.0);
    CHECK(std::sqrt(diff / norm) <= 1e-3);
  }
  // Bad weights and both losses at once are refused.
  CHECK_THROWS_AS(SilhouetteCost(scene, 0, pixels, mask, 1, 0.1, 0, 0.1), InvalidInput);
  CHECK_THROWS_AS(SilhouetteCost(scene, 0, pixels, mask, 1, 0, 0, 0, std::vector<float>(3, 1.0f)), InvalidInput);
  std::vector<float> negative(pixels.size(), 1.0f);
  negative[7] = -1;
  CHECK_THROWS_AS(SilhouetteCost(scene, 0, pixels, mask, 1, 0, 0, 0, negative), InvalidInput);
}

TEST_CASE("silhouette fit: a translated target's masks give back the translation", "[optim][fit]") {
  const Fit f;
  SilhouetteScene scene(f.g, f.cage, f.views);
  Mesh truth = f.cage;
  truth.V.rowwise() += Eigen::RowVector3d(0.06, -0.04, 0.05);
  std::vector<std::vector<float>> masks;
  double coverage = 0;
  for (int v = 0; v < 3; ++v) {
    masks.push_back(scene.alpha_image(truth.V, v));
    for (float a : masks.back()) coverage += a > 0.5f;
  }
  CHECK(coverage > 300);  // the object covers a good part of the views
  ceres::Solver::Summary summary;
  const Eigen::MatrixX3d V = fit(scene, masks, summary);
  const double diag = (f.cage.V.colwise().maxCoeff() - f.cage.V.colwise().minCoeff()).norm();
  const double err = (V - truth.V).cwiseAbs().maxCoeff() / diag;
  INFO(summary.BriefReport() << "; vertex error " << err << " × the cage's diagonal");
  CHECK(summary.termination_type == ceres::CONVERGENCE);
  CHECK(err <= 1e-4);
}

TEST_CASE("silhouette fit: the rest scene's own masks leave the cage where it is", "[optim][fit]") {
  const Fit f;
  SilhouetteScene scene(f.g, f.cage, f.views);
  std::vector<std::vector<float>> masks;
  for (int v = 0; v < 3; ++v) masks.push_back(scene.alpha_image(f.cage.V, v));
  ceres::Solver::Summary summary;
  const Eigen::MatrixX3d V = fit(scene, masks, summary);
  INFO(summary.BriefReport());
  CHECK((V - f.cage.V).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("cage fit: binary masks of a translated scene, a small object skips the coarse level; held vertices stay put",
          "[optim][fit]") {
  Fit f;
  f.g.opacity_logits.setConstant(4.0f);  // opaque, as a trained object's Gaussians
  Mesh truth = f.cage;
  truth.V.rowwise() += Eigen::RowVector3d(0.06, -0.04, 0.05);
  // Masks at 4× the fit's 40 pixels (the scene is 5 fit pixels across).
  const std::vector<Camera> fine = times_four(f.views);
  SilhouetteScene scene(f.g, f.cage, fine);
  const std::vector<Image> masks = binary_masks(scene, truth.V);
  CageFitOptions o;
  o.resolution = 40;
  o.sharpness = 10;
  const Gaussians moved = scene.deformed(truth.V);
  auto rms = [&](const Mesh& c) {
    const Gaussians g = scene.deformed(c.V);
    return std::sqrt((g.means - moved.means).cast<double>().rowwise().squaredNorm().mean());
  };
  const CageFitResult r = fit_cage_to_masks(f.g, f.cage, fine, masks, o);
  REQUIRE(r.iou_after.size() == 3);
  // The rounds of one level: at 20 pixels the object would span under 24 (it spans about 5
  // here), too few for an outline, so the coarse level is skipped.
  REQUIRE(r.levels.size() == static_cast<std::size_t>(o.rounds));
  for (const CageFitLevel& l : r.levels) CHECK(l.resolution == 40);
  for (const CageFitLevel& l : r.levels) CHECK(l.rim_points > 0);
  INFO("IoU " << r.iou_before[0] << " → " << r.iou_after[0] << "; RMS " << rms(r.fitted) << " (rest " << rms(f.cage)
              << ")");
  for (int v = 0; v < 3; ++v) CHECK(r.iou_after[v] >= 0.97);
  CHECK(rms(r.fitted) < 0.2 * rms(f.cage));
  CHECK(r.det_min > 0.5);
  // The same with a Cauchy loss and the outline's pixels weighted up.
  CageFitOptions robust = o;
  robust.cauchy = 0.3;
  robust.edge_weight = 4;
  const CageFitResult c = fit_cage_to_masks(f.g, f.cage, fine, masks, robust);
  INFO("Cauchy and edge weights: IoU " << c.iou_after[0] << "; RMS " << rms(c.fitted));
  for (int v = 0; v < 3; ++v) CHECK(c.iou_after[v] >= 0.97);
  CHECK(rms(c.fitted) < 0.2 * rms(f.cage));
  CHECK(c.fitted.V != r.fitted.V);  // (the options do reach the costs)
  // Half the cage held: those vertices keep their rest coordinates to the bit.
  o.fixed.assign(static_cast<std::size_t>(f.cage.V.rows()), false);
  for (Eigen::Index j = 0; j < f.cage.V.rows(); ++j) o.fixed[static_cast<std::size_t>(j)] = f.cage.V(j, 0) < 0;
  const CageFitResult h = fit_cage_to_masks(f.g, f.cage, fine, masks, o);
  double moved_free = 0;
  for (Eigen::Index j = 0; j < f.cage.V.rows(); ++j) {
    if (o.fixed[static_cast<std::size_t>(j)])
      CHECK(h.fitted.V.row(j) == f.cage.V.row(j));
    else
      moved_free = std::max(moved_free, (h.fitted.V.row(j) - f.cage.V.row(j)).norm());
  }
  CHECK(moved_free > 0.01);  // the free half did move towards the masks
  // Bad input: counts that do not match, no iterations or levels.
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, {masks[0]}, o), InvalidInput);
  CageFitOptions bad = o;
  bad.fixed.pop_back();
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, masks, bad), InvalidInput);
  bad = CageFitOptions{};
  bad.levels = 0;
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, masks, bad), InvalidInput);
  bad = CageFitOptions{};
  bad.huber = 0.1, bad.cauchy = 0.1;  // one loss or the other
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, masks, bad), InvalidInput);
  bad = CageFitOptions{};
  bad.edge_weight = -1;
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, masks, bad), InvalidInput);
}

TEST_CASE("cage fit: an acceptance test cuts rounds back; an actual silhouette sets where the fit settles",
          "[optim][fit]") {
  Fit f;
  f.g.opacity_logits.setConstant(4.0f);
  const std::vector<Camera> fine = times_four(f.views);
  SilhouetteScene probe(f.g, f.cage, fine);
  const Eigen::RowVector3d t(0.06, -0.04, 0.05);
  const std::vector<Image> masks = binary_masks(probe, f.cage.V.rowwise() + t);
  CageFitOptions o;
  o.resolution = 40;
  o.sharpness = 10;
  // Only cages whose vertices move at most 0.03 along x are acceptable (the truth moves 0.06):
  // every round ends acceptable, some cut back.
  CageFitOptions held = o;
  held.valid = [&](const Eigen::MatrixX3d& V) { return ((V - f.cage.V).col(0).array() <= 0.03).all(); };
  const CageFitResult h = fit_cage_to_masks(f.g, f.cage, fine, masks, held);
  CHECK(((h.fitted.V - f.cage.V).col(0).array() <= 0.03).all());
  int cut = 0;
  for (const CageFitLevel& l : h.levels) cut += l.kept < 1;
  CHECK(cut > 0);
  CHECK((h.fitted.V - f.cage.V).col(0).mean() > 0.015);  // it went towards the truth as far as it may
  // An actual silhouette: the stand-in's, seen shifted by s. The masks are matched where
  // stand-in + s = truth, i.e. at the translation t − s, not t; the IoU reported is the actual's.
  const Eigen::RowVector3f s(0.03f, 0, 0);
  CageFitOptions shifted = o;
  int calls = 0;
  shifted.actual = [&](const Eigen::MatrixX3d& V, const std::vector<Camera>& views) {
    ++calls;
    Gaussians g = probe.deformed(V);
    g.means.rowwise() += s;
    std::vector<std::vector<float>> out;
    SilhouetteRasterizer raster;
    for (const Camera& c : views) {
      out.emplace_back();
      raster.alpha(g, c, RasterOptions{}, out.back());
    }
    return out;
  };
  const CageFitResult a = fit_cage_to_masks(f.g, f.cage, fine, masks, shifted);
  const Eigen::RowVector3d moved = (a.fitted.V - f.cage.V).colwise().mean();
  INFO("mean motion " << moved << "; actual IoU after " << a.iou_after[0] << ", stand-in's "
                      << a.stand_in_iou_after[0]);
  CHECK(calls >= 2 + o.rounds);  // before, each round, after
  CHECK(std::abs(moved.x() - 0.03) < 0.012);
  CHECK(std::abs(moved.y() - t.y()) < 0.012);
  REQUIRE(a.stand_in_iou_after.size() == 3);
  for (int v = 0; v < 3; ++v) {
    CHECK(a.iou_after[v] >= 0.95);
    CHECK(a.iou_after[v] > a.stand_in_iou_after[v]);  // the stand-in itself sits 0.03 off the masks
  }
  // An unacceptable start is refused.
  CageFitOptions never = o;
  never.valid = [](const Eigen::MatrixX3d&) { return false; };
  CHECK_THROWS_AS(fit_cage_to_masks(f.g, f.cage, fine, masks, never), InvalidInput);
}
