// fitbench: the cage fit's acceptance figures for `make bench`. A scene, its cage and a hidden
// ground-truth target cage: masks of the ground truth rendered from an orbit of views, the cage
// fitted from its rest pose (sd::fit_cage_to_masks), then judged on views the fit never saw
// (IoU of the fitted scene's silhouette against the truth's, beside the rest scene's), by the RMS
// distance of the fitted scene's Gaussian centres to the truth's, and by time. Also the single
// sketch: the mask of one view alone. With --field and --edit, the same for a radiance field: the
// edit file's last edit is the hidden truth, its inner cage fitted from rest through the field's
// density Gaussians, judged on the field's own renders.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/nested.h>
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/io.h>
#include <sd/optim/cage_fit.h>
#include <sd/radiance/edit.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/edit/apply.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/silhouette.h>

#include <Eigen/LU>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "support/cli.h"
#include "support/fit.h"
#include "support/paths.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

std::vector<float> alpha_of(const Gaussians& g, const Camera& cam, const RasterOptions& o) {
  SilhouetteRasterizer r;
  std::vector<float> a;
  r.alpha(g, cam, o, a);
  return a;
}

Image mask_of(const std::vector<float>& alpha, const Camera& cam) {
  Image m(cam.width, cam.height, 1);
  for (std::size_t p = 0; p < alpha.size(); ++p) m.data[p] = alpha[p] >= 0.5f ? 1.0f : 0.0f;
  return m;
}

Gaussians deformed(CageDeformer& d, const Gaussians& rest, const Mesh& target) {
  Gaussians g = rest;
  d.deform(target, g);
  return g;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / double(v.size());
}

// The field case: masks of the field through the truth edit from an orbit, the inner cage fitted
// from rest on the field's density Gaussians, judged on the field's renders from other views and
// by the RMS distance of those Gaussians' centres pushed by the fitted and by the true edit.
nlohmann::json field_case(const std::string& field_path, const std::string& edit_path, const std::string& name,
                          CageFitOptions fo, int views, double elevation, int subdivisions, double sketch_arap,
                          bool orbit, bool sketch) {
  const NerfModel model = NerfModel::load(field_path);
  const SceneContent part = [&](const fs::path&, const Region& region) { return field_content(model, region); };
  const EditFile spec = read_edit_file(edit_path, part);
  const EditEntry& last = spec.edits.back();

  fo.raster.antialiased = true;
  const tools::FieldView truth(model, edit_maps(spec)), rest(model, tools::maps_with_last(spec, last.inner.V));
  OrbitOptions oo;
  oo.count = 2 * views;
  oo.width = oo.height = fo.resolution;
  oo.elevation_deg = elevation;
  const auto points = occupied_points(model);
  const std::vector<Camera> low = orbit_cameras(points, oo);
  oo.elevation_deg = elevation + 15;
  const std::vector<Camera> high = orbit_cameras(points, oo);
  std::vector<Camera> fit_cams, judge_cams;
  for (int k = 0; k < 2 * views; ++k) (k % 2 ? judge_cams : fit_cams).push_back(k % 2 ? high[k] : low[k]);
  std::vector<Image> masks;
  for (const Camera& c : fit_cams) masks.push_back(mask_of(truth.alpha(model, c), c));
  if (subdivisions == 0) subdivisions = tools::auto_subdivisions(model, fit_cams, fo.resolution);
  Gaussians content = density_gaussians(model, subdivisions);
  if (spec.edits.size() > 1) {
    std::vector<NestedCageMap> earlier = edit_maps(spec);
    earlier.pop_back();
    edit_gaussians(content, earlier);
  }
  const NestedCageMap rest_map(last.inner, last.inner.V, last.outer, last.options);
  const Eigen::MatrixX3d x = content.means.cast<double>();
  const CageBinding probe = rest_map.bind(x);  // (the fit binds its own copy)
  const std::vector<NestedCageMap> truth_maps = edit_maps(spec);
  const double diag = (x.colwise().maxCoeff() - x.colwise().minCoeff()).norm();
  // How well the density Gaussians stand for the field (at rest, the mask views), and the truth's
  // own det J range at them.
  std::vector<double> stand_in;
  for (const Camera& c : fit_cams) {
    SilhouetteRasterizer sr;
    std::vector<float> a;
    sr.alpha(content, c, fo.raster, a);
    stand_in.push_back(silhouette_iou(a, rest.alpha(model, c)));
  }
  double truth_det_min = 1;
  const Eigen::MatrixX3d d_truth = last.target - last.inner.V;
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    if (probe.inside(i) < 0.5f) continue;
    Eigen::Vector3d f;
    Eigen::Matrix3d J;
    probe.map(i, x.row(i).transpose(), d_truth, f, &J);
    truth_det_min = std::min(truth_det_min, J.determinant());
  }
  std::printf("density Gaussians against the field at rest: IoU %.4f; the truth's det J min %.3f\n", mean(stand_in),
              truth_det_min);
  std::printf(
      "%-10s %-7s %5s %7s %9s %9s %9s %9s %9s %8s %6s  (a radiance field: %lld density Gaussians, %d^3 a cell)\n",
      "case", "masks", "views", "it", "IoU fit", "judge rest", "judge fit", "RMS/diag", "rest RMS", "det min", "s",
      static_cast<long long>(content.size()), subdivisions);
  nlohmann::json rows = nlohmann::json::array();
  auto judge = [&](const char* mode, const std::vector<Camera>& cams, const std::vector<Image>& ms) {
    const auto tf = std::chrono::steady_clock::now();
    fo.actual = tools::field_silhouettes(model, spec);
    fo.valid = tools::valid_last_edit(spec);
    const CageFitResult r = fit_cage_to_masks(content, last.inner, rest_map.bind(x), cams, ms, fo);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tf).count();
    const tools::FieldView fitted(model, tools::maps_with_last(spec, r.fitted.V));
    std::vector<double> mask_fit, judge_rest, judge_fit;
    for (std::size_t v = 0; v < cams.size(); ++v) {
      std::vector<float> m(ms[v].data.begin(), ms[v].data.end());
      mask_fit.push_back(silhouette_iou(fitted.alpha(model, cams[v]), m));
    }
    for (const Camera& c : judge_cams) {
      const std::vector<float> t = truth.alpha(model, c);
      judge_rest.push_back(silhouette_iou(rest.alpha(model, c), t));
      judge_fit.push_back(silhouette_iou(fitted.alpha(model, c), t));
    }
    // The density Gaussians' centres through the fitted and the true last edit.
    const Eigen::MatrixX3d d_fit = r.fitted.V - last.inner.V;
    double se = 0, se_rest = 0;
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      const Eigen::Vector3d p = x.row(i).transpose(), t = truth_maps.back().forward(p);
      Eigen::Vector3d f;
      probe.map(i, p, d_fit, f, nullptr);
      se += (f - t).squaredNorm(), se_rest += (p - t).squaredNorm();
    }
    const double rms = std::sqrt(se / double(x.rows())) / diag, rms_rest = std::sqrt(se_rest / double(x.rows())) / diag;
    std::printf("%-10s %-7s %5zu %7d %9.4f %9.4f %9.4f %8.2f%% %8.2f%% %8.3f %6.1f\n", name.c_str(), mode, cams.size(),
                r.iterations, mean(mask_fit), mean(judge_rest), mean(judge_fit), 100 * rms, 100 * rms_rest, r.det_min,
                seconds);
    std::fflush(stdout);
    rows.push_back({{"case", name},
                    {"mode", mode},
                    {"mask_views", cams.size()},
                    {"iterations", r.iterations},
                    {"mask_iou_after", mask_fit},
                    {"judge_iou_rest", judge_rest},
                    {"judge_iou_fit", judge_fit},
                    {"mean_judge_iou_rest", mean(judge_rest)},
                    {"mean_judge_iou_fit", mean(judge_fit)},
                    {"rms_over_diagonal", rms},
                    {"rest_rms_over_diagonal", rms_rest},
                    {"det_j_min", r.det_min},
                    {"levels", tools::fit_levels_json(r)},
                    {"seconds", seconds}});
  };
  if (orbit) judge("orbit", fit_cams, masks);
  fo.arap = sketch_arap;
  if (sketch) judge("sketch", {fit_cams.front()}, {masks.front()});
  return {{"field", field_path},
          {"edit", edit_path},
          {"density_gaussians", content.size()},
          {"subdivisions", subdivisions},
          {"stand_in_iou_at_rest", mean(stand_in)},
          {"truth_det_j_min", truth_det_min},
          {"rows", rows}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Benchmark the cage fit: masks of a hidden ground-truth cage's deformation from an orbit of views, the rest cage "
      "fitted to them, judged on other views and against the truth's Gaussian centres; then one view's mask alone (a "
      "sketch)."};
  std::string scene_path, cage_path, truth_path, report_path, name = "case", field_path, edit_path;
  CageFitOptions fo;
  fo.resolution = 128;
  fo.sharpness = 10;
  int views = 8, threads = 0;
  double elevation = 20;
  bool sketch = true, orbit = true;
  double sketch_arap = 3;
  app.add_option("--scene", scene_path, "the scene at rest")->check(CLI::ExistingFile);
  app.add_option("--cage", cage_path, "its cage at rest")->check(CLI::ExistingFile);
  app.add_option("--truth", truth_path, "the hidden target cage (same topology)")->check(CLI::ExistingFile);
  app.add_option("--field", field_path, "instead: a radiance field (.ngp) ...")->check(CLI::ExistingFile);
  app.add_option("--edit", edit_path, "... and an edit file whose last edit is the hidden truth")
      ->check(CLI::ExistingFile);
  int subdivisions = 0;
  app.add_option("--field-subdivisions", subdivisions, "density Gaussians per occupied cell, N^3 (as cagefit; 0: auto)")
      ->check(CLI::Range(0, 8));
  app.add_option("--name", name, "names the case in the table");
  app.add_option("--views", views, "mask views on an orbit (default 8)")->check(CLI::Range(1, 64));
  app.add_option("--elevation", elevation,
                 "their elevation in degrees (default 20; the judging views are 15 higher, "
                 "between them in azimuth)");
  app.add_option("--resolution", fo.resolution, "mask and fit resolution (default 128)")->check(CLI::Range(16, 1024));
  app.add_option("--levels", fo.levels, "coarse-to-fine levels (default as cagefit)")->check(CLI::Range(1, 6));
  app.add_option("--iterations", fo.iterations, "iterations per level (default as cagefit)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--rounds", fo.rounds, "rounds per level (default as cagefit)")->check(CLI::Range(1, 100));
  app.add_option("--arap", fo.arap, "ARAP weight (default as cagefit)")->check(CLI::NonNegativeNumber);
  app.add_option("--boundary", fo.boundary, "boundary weight (default as cagefit)")->check(CLI::NonNegativeNumber);
  app.add_option("--inversion", fo.inversion, "inversion weight (default as cagefit)")->check(CLI::NonNegativeNumber);
  app.add_option("--laplacian", fo.laplacian, "Laplacian weight (default as cagefit)")->check(CLI::NonNegativeNumber);
  app.add_option("--sketch", sketch, "also fit to the first view's mask alone (default true)");
  app.add_option("--sketch-arap", sketch_arap, "ARAP weight of the sketch fit (default 3, as cagefit --sketch)")
      ->check(CLI::NonNegativeNumber);
  std::string solver = "auto";
  app.add_option("--solver", solver, "auto, dense or cg (as cagefit)")->check(CLI::IsMember({"auto", "dense", "cg"}));
  app.add_option("--orbit", orbit, "fit to every view's mask (default true)");
  app.add_option("--sketch-depth", fo.sketch_depth, "sketch: weight of depth displacement (default as cagefit)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--report", report_path, "write a JSON report here");
  tools::add_threads_option(app, threads);
  return tools::run_tool("fitbench", argc, argv, app, [&]() -> int {
    if (field_path.empty() != edit_path.empty()) throw InvalidInput("--field and --edit go together");
    if (field_path.empty() && (scene_path.empty() || cage_path.empty() || truth_path.empty()))
      throw InvalidInput("give --scene, --cage and --truth (or --field and --edit)");
    fo.solver = tools::parse_fit_solver(solver);
    if (!field_path.empty()) {
      if (app.count("--arap") == 0) fo.arap = 30;  // as cagefit --edit
      const tools::ThreadLimit limit(threads);
      tools::PathPlan paths;
      paths.read("--field", field_path);
      paths.read("--edit", edit_path);
      paths.write("--report", report_path);
      paths.check();
      const nlohmann::json rep =
          field_case(field_path, edit_path, name, fo, views, elevation, subdivisions, sketch_arap, orbit, sketch);
      if (!report_path.empty()) tools::write_report(report_path, rep);
      return 0;
    }
    tools::PathPlan paths;
    paths.read("--scene", scene_path);
    paths.read("--cage", cage_path);
    paths.read("--truth", truth_path);
    paths.write("--report", report_path);
    paths.check();
    const tools::ThreadLimit limit(threads);
    const Gaussians rest = read_gaussians(scene_path);
    const Mesh cage = read_mesh(cage_path), truth = read_mesh(truth_path);
    fo.raster.antialiased = marked_mip_splatting(rest);
    CageDeformer deformer(cage);
    deformer.bind(rest);
    const Gaussians target = deformed(deformer, rest, truth);
    // Mask views on an orbit; judging views between them in azimuth and higher.
    OrbitOptions oo;
    oo.count = 2 * views;
    oo.width = oo.height = fo.resolution;
    oo.elevation_deg = elevation;
    std::vector<Camera> fit_cams, judge_cams;
    const std::vector<Camera> low = orbit_cameras(target.means, oo);
    oo.elevation_deg = elevation + 15;
    const std::vector<Camera> high = orbit_cameras(target.means, oo);
    for (int k = 0; k < 2 * views; ++k) (k % 2 ? judge_cams : fit_cams).push_back(k % 2 ? high[k] : low[k]);
    std::vector<Image> masks;
    for (const Camera& c : fit_cams) masks.push_back(mask_of(alpha_of(target, c, fo.raster), c));
    const double diag = (rest.means.colwise().maxCoeff() - rest.means.colwise().minCoeff()).cast<double>().norm();

    nlohmann::json rows = nlohmann::json::array();
    std::printf("%-10s %-7s %5s %7s %9s %9s %9s %9s %9s %8s %6s\n", "case", "masks", "views", "it", "IoU fit",
                "judge rest", "judge fit", "RMS/diag", "rest RMS", "det min", "s");
    auto judge = [&](const char* mode, const std::vector<Camera>& cams, const std::vector<Image>& ms) {
      const CageFitResult r = fit_cage_to_masks(rest, cage, cams, ms, fo);
      const Gaussians fitted = deformed(deformer, rest, r.fitted);
      std::vector<double> judge_rest, judge_fit;
      for (const Camera& c : judge_cams) {
        const std::vector<float> t = alpha_of(target, c, fo.raster);
        judge_rest.push_back(silhouette_iou(alpha_of(rest, c, fo.raster), t));
        judge_fit.push_back(silhouette_iou(alpha_of(fitted, c, fo.raster), t));
      }
      double se = 0, se_rest = 0;
      for (Eigen::Index i = 0; i < rest.size(); ++i) {
        se += (fitted.means.row(i) - target.means.row(i)).cast<double>().squaredNorm();
        se_rest += (rest.means.row(i) - target.means.row(i)).cast<double>().squaredNorm();
      }
      const double rms = std::sqrt(se / double(rest.size())) / diag,
                   rms_rest = std::sqrt(se_rest / double(rest.size())) / diag;
      const nlohmann::json levels = tools::fit_levels_json(r);
      std::printf("%-10s %-7s %5zu %7d %9.4f %9.4f %9.4f %8.2f%% %8.2f%% %8.3f %6.1f\n", name.c_str(), mode,
                  cams.size(), r.iterations, mean(r.iou_after), mean(judge_rest), mean(judge_fit), 100 * rms,
                  100 * rms_rest, r.det_min, r.seconds);
      std::fflush(stdout);
      rows.push_back({{"case", name},
                      {"mode", mode},
                      {"mask_views", cams.size()},
                      {"iterations", r.iterations},
                      {"mask_iou_before", r.iou_before},
                      {"mask_iou_after", r.iou_after},
                      {"judge_iou_rest", judge_rest},
                      {"judge_iou_fit", judge_fit},
                      {"mean_judge_iou_rest", mean(judge_rest)},
                      {"mean_judge_iou_fit", mean(judge_fit)},
                      {"rms_over_diagonal", rms},
                      {"rest_rms_over_diagonal", rms_rest},
                      {"det_j_min", r.det_min},
                      {"det_j_max", r.det_max},
                      {"arap_energy", r.arap_energy},
                      {"levels", levels},
                      {"seconds", r.seconds}});
    };
    if (orbit) judge("orbit", fit_cams, masks);
    const double orbit_arap = fo.arap;
    if (sketch) {
      fo.arap = sketch_arap;
      judge("sketch", {fit_cams.front()}, {masks.front()});
    }
    if (!report_path.empty())
      tools::write_report(report_path, {{"scene", scene_path},
                                        {"cage", cage_path},
                                        {"truth", truth_path},
                                        {"resolution", fo.resolution},
                                        {"levels", fo.levels},
                                        {"iterations_per_level", fo.iterations},
                                        {"arap", orbit_arap},
                                        {"sketch_arap", sketch_arap},
                                        {"boundary", fo.boundary},
                                        {"inversion", fo.inversion},
                                        {"rows", rows}});
    return 0;
  });
}
