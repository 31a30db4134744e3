// fitbench: the cage fit's acceptance figures for `make bench`. A scene, its cage and a hidden
// ground-truth target cage: masks of the ground truth rendered from an orbit of views, the cage
// fitted from its rest pose (sd::optim::fit_cage_to_masks), then judged on views the fit never saw
// (IoU of the fitted scene's silhouette against the truth's, beside the rest scene's), by the RMS
// distance of the fitted scene's Gaussian centres to the truth's, and by time. Also the single
// sketch: the mask of one view alone.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/io.h>
#include <sd/optim/cage_fit.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/silhouette.h>

#include <cmath>
#include <cstdio>

#include "cli.h"
#include "fit.h"
#include "paths.h"
#include "view.h"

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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Benchmark the cage fit: masks of a hidden ground-truth cage's deformation from an orbit of views, the rest cage "
      "fitted to them, judged on other views and against the truth's Gaussian centres; then one view's mask alone (a "
      "sketch)."};
  std::string scene_path, cage_path, truth_path, report_path, name = "case";
  optim::CageFitOptions fo;
  fo.resolution = 128;
  fo.sharpness = 10;
  int views = 8, threads = 0;
  double elevation = 20;
  bool sketch = true, orbit = true;
  double sketch_arap = 3;
  app.add_option("--scene", scene_path, "the scene at rest")->required()->check(CLI::ExistingFile);
  app.add_option("--cage", cage_path, "its cage at rest")->required()->check(CLI::ExistingFile);
  app.add_option("--truth", truth_path, "the hidden target cage (same topology)")->required()->check(CLI::ExistingFile);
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
    tools::PathPlan paths;
    paths.read("--scene", scene_path);
    paths.read("--cage", cage_path);
    paths.read("--truth", truth_path);
    paths.write("--report", report_path);
    paths.check();
    const tools::ThreadLimit limit(threads);
    fo.solver = tools::parse_fit_solver(solver);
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
      const optim::CageFitResult r = optim::fit_cage_to_masks(rest, cage, cams, ms, fo);
      const Gaussians fitted = deformed(deformer, rest, r.fitted);
      std::vector<double> judge_rest, judge_fit;
      for (const Camera& c : judge_cams) {
        const std::vector<float> t = alpha_of(target, c, fo.raster);
        judge_rest.push_back(optim::silhouette_iou(alpha_of(rest, c, fo.raster), t));
        judge_fit.push_back(optim::silhouette_iou(alpha_of(fitted, c, fo.raster), t));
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
