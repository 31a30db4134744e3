// cagefit: fit a cage to silhouettes — masks from several views, or one sketched mask for one
// view — so that the scene deformed by the fitted cage shows those outlines (sd::optim).
#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/io.h>
#include <sd/optim/cage_fit.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/scene_io.h>

#include <cstdio>

#include "cli.h"
#include "fit.h"
#include "paths.h"
#include "spec.h"
#include "view.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {
// The mask at `cam`'s size (area resampled, inside at ½) and its outline: inside pixels with a
// 4-neighbour outside, or on the image's edge.
std::vector<std::uint8_t> outline_of(const std::vector<float>& m, int w, int h) {
  std::vector<std::uint8_t> out(m.size(), 0);
  auto in = [&](int x, int y) { return x >= 0 && y >= 0 && x < w && y < h && m[std::size_t(y) * w + x] >= 0.5f; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      out[std::size_t(y) * w + x] = in(x, y) && (!in(x - 1, y) || !in(x + 1, y) || !in(x, y - 1) || !in(x, y + 1));
  return out;
}

// A render of `g` with the outline drawn over it in magenta.
Image render_with_outline(const Gaussians& g, const Camera& cam, const RasterOptions& o,
                          const std::vector<std::uint8_t>& outline) {
  Rasterizer raster;
  RenderResult rr;
  raster.render(g, cam, o, rr);
  Image im(cam.width, cam.height, 3);
  im.data.assign(rr.rgb.begin(), rr.rgb.end());
  for (std::size_t p = 0; p < outline.size(); ++p)
    if (outline[p]) im.data[3 * p] = 1.0f, im.data[3 * p + 1] = 0.1f, im.data[3 * p + 2] = 0.9f;
  return im;
}

// DIR/sheet_<name>.png per view: the rest scene | the target mask | the fitted scene, the
// mask's outline over both renders, at 256 to 512 pixels along the longer side.
nlohmann::json write_sheets(const fs::path& dir, const Gaussians& rest, const Gaussians& fitted,
                            const std::vector<Camera>& cameras, const std::vector<std::string>& names,
                            const std::vector<Image>& masks, const RasterOptions& raster) {
  fs::create_directories(dir);
  RasterOptions o = raster;
  o.background = {0.12f, 0.12f, 0.14f};
  nlohmann::json files = nlohmann::json::array();
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    const int side = std::max(cameras[v].width, cameras[v].height);
    const Camera cam = side > 512   ? optim::scaled_camera(cameras[v], 512)
                       : side < 256 ? optim::scaled_camera(cameras[v], 256)
                                    : cameras[v];
    const std::vector<float> m = optim::resample_mask(masks[v], cam.width, cam.height);
    const std::vector<std::uint8_t> line = outline_of(m, cam.width, cam.height);
    Image mask(cam.width, cam.height, 3);
    for (std::size_t p = 0; p < m.size(); ++p)
      for (int c = 0; c < 3; ++c) mask.data[3 * p + c] = m[p];
    const fs::path path = dir / ("sheet_" + names[v] + ".png");
    write_image(path,
                side_by_side({render_with_outline(rest, cam, o, line), mask, render_with_outline(fitted, cam, o, line)},
                             {"rest", "target mask", "fitted"}));
    files.push_back(path.string());
  }
  return files;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Fit a cage to silhouettes: the scene deformed by the fitted cage shows the masks' outlines.\n"
      "  cagefit scene.ply --cage cage.obj --masks DIR --cameras cameras.json -o fitted.obj\n"
      "  cagefit scene.ply --cage cage.obj --sketch outline.png --view NAME --cameras cameras.json -o fitted.obj\n"
      "Masks: DIR/<camera name>.png for every camera (any 8-bit image of any size; its first channel at 128 or more is "
      "inside). The fitted cage keeps the input's vertex order and faces (a splatdeform --target)."};
  std::string scene_path, cage_path, masks_dir, cameras_path, sketch, view_name, out, deformed_path, report_path,
      render_dir;
  std::vector<std::string> fixed;
  optim::CageFitOptions fo;
  std::string weights = "uniform";
  int threads = 0;
  bool quiet = false;
  app.add_option("scene", scene_path, "the 3DGS scene at rest (PLY or .splat)")->required()->check(CLI::ExistingFile);
  app.add_option("--cage", cage_path, "its cage at rest (OBJ, PLY, OFF)")->required()->check(CLI::ExistingFile);
  app.add_option("--masks", masks_dir, "folder of masks, one per camera")->check(CLI::ExistingDirectory);
  app.add_option("--cameras", cameras_path, "cameras.json or transforms.json of the masks")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--sketch", sketch, "one mask for one view (--view) instead of --masks")->check(CLI::ExistingFile);
  app.add_option("--view", view_name, "with --sketch: the camera it was drawn for (its name)");
  app.add_option("-o,--out", out, "the fitted cage (OBJ keeps the vertex order)")->required();
  app.add_option("--deformed", deformed_path, "also write the scene deformed by the fitted cage");
  app.add_option("--fixed", fixed,
                 "vertices held where they are (a region as cageedit --region takes it); repeat to add");
  app.add_option(
         "--arap", fo.arap,
         "weight of the as-rigid-as-possible term (default 10; 3 with --sketch, where one view's data weighs less)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--laplacian", fo.laplacian, "weight of the Laplacian (smoothness) of the displacement (default 0)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--inversion", fo.inversion,
                 "weight of the penalty on det J < 0.2 at the Gaussians, against folds (default 10; 0: off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--sketch-depth", fo.sketch_depth,
         "with one view: weight of the vertices' motion along its axis, which an outline cannot show (default 1)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--weights", weights, "ARAP edge weights: uniform or cotangent")
      ->check(CLI::IsMember({"uniform", "cotangent"}));
  app.add_option("--huber", fo.huber, "Huber threshold on each pixel's alpha − mask (default 0: squares)")
      ->check(CLI::NonNegativeNumber);
  fo.sharpness = 10;
  app.add_option("--sharpness", fo.sharpness,
                 "sharpen the render's alpha about 1/2 before comparing it with the masks (default 10; 0: off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--resolution", fo.resolution,
                 "pixels along each view's longer side at the finest level (default 128)")
      ->check(CLI::Range(8, 4096));
  app.add_option("--levels", fo.levels,
                 "coarse to fine: fit at resolution/2^(levels-1) first, doubling up to --resolution (default 2)")
      ->check(CLI::Range(1, 8));
  app.add_option("--iterations", fo.iterations, "Levenberg–Marquardt iterations at most, per level (default 30)")
      ->check(CLI::Range(1, 10000));
  app.add_option("--rounds", fo.rounds, "rounds per level, each picking the pixels and rim points again (default 4)")
      ->check(CLI::Range(1, 100));
  app.add_option("--boundary", fo.boundary,
                 "weight of the boundary term: the render's rim pulled onto the masks' outlines (default 1; 0: off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--render-dir", render_dir,
                 "write DIR/sheet_<view>.png: rest | target mask | fitted, the mask's outline drawn over the renders");
  std::string solver = "auto";
  app.add_option("--solver", solver,
                 "each step's linear solver: dense (normal Cholesky, exact), cg (conjugate gradients, inexact, no JᵀJ) "
                 "or auto (cg above 500 cage vertices or 5000 residual rows, dense below; default)")
      ->check(CLI::IsMember({"auto", "dense", "cg"}));
  app.add_option("--report", report_path, "write a JSON report here");
  tools::add_threads_option(app, threads);
  app.add_flag("-q,--quiet", quiet, "no progress lines");
  return tools::run_tool("cagefit", argc, argv, app, [&]() -> int {
    if (masks_dir.empty() == sketch.empty()) throw InvalidInput("give either --masks DIR or --sketch FILE --view NAME");
    if (!sketch.empty() && view_name.empty())
      throw InvalidInput("--sketch needs --view NAME (the camera it was drawn for)");
    if (sketch.empty() && !view_name.empty()) throw InvalidInput("--view goes with --sketch");
    // The cameras first (small): they name the masks, which are inputs no output may replace.
    std::vector<Camera> cameras = tools::read_camera_file(cameras_path);
    const std::vector<std::string> names = tools::unique_frame_names(cameras);
    std::vector<fs::path> mask_paths;
    if (!sketch.empty()) {
      std::size_t k = 0;
      while (k < cameras.size() && names[k] != view_name && cameras[k].name != view_name) ++k;
      if (k == cameras.size()) throw InvalidInput("--view " + view_name + ": no such camera in " + cameras_path);
      cameras = {cameras[k]};
      mask_paths.push_back(sketch);
    } else {
      for (std::size_t k = 0; k < cameras.size(); ++k) {
        const fs::path m = fs::path(masks_dir) / (names[k] + ".png");
        if (!fs::exists(m))
          throw InvalidInput(masks_dir + ": no mask for camera '" + names[k] + "' (expected " + m.string() + ")");
        mask_paths.push_back(m);
      }
    }
    tools::PathPlan paths;
    paths.read("scene", scene_path);
    paths.read("--cage", cage_path);
    paths.read("--cameras", cameras_path);
    for (const fs::path& m : mask_paths) paths.read("mask", m);
    paths.write("-o", out);
    paths.write("--deformed", deformed_path);
    paths.write("--report", report_path);
    const std::vector<std::string> sheet_names = tools::unique_frame_names(cameras);
    if (!render_dir.empty())
      for (const std::string& n : sheet_names)
        paths.write("--render-dir sheet", fs::path(render_dir) / ("sheet_" + n + ".png"));
    paths.check();
    const tools::ThreadLimit limit(threads);
    const Gaussians scene = tools::doing("reading " + scene_path, [&] { return read_gaussians(scene_path); });
    const Mesh cage = tools::doing("reading " + cage_path, [&] { return read_mesh(cage_path); });
    if (cage.F.rows() == 0) throw InvalidInput(cage_path + ": no faces");
    std::vector<Image> masks;
    for (const fs::path& m : mask_paths)
      masks.push_back(tools::doing("reading " + m.string(), [&] { return read_image(m); }));
    if (!sketch.empty() && app.count("--arap") == 0) fo.arap = 3;
    fo.solver = tools::parse_fit_solver(solver);
    fo.weights = weights == "cotangent" ? optim::EdgeWeights::Cotangent : optim::EdgeWeights::Uniform;
    fo.raster.antialiased = marked_mip_splatting(scene);
    if (!fixed.empty()) {
      fo.fixed.assign(static_cast<std::size_t>(cage.V.rows()), false);
      for (const std::string& r : fixed) {
        const std::vector<bool> s = select_region(cage, tools::parse_region(r));
        for (std::size_t i = 0; i < s.size(); ++i) fo.fixed[i] = fo.fixed[i] || s[i];
      }
    }
    if (!quiet)
      fo.progress = [](const optim::CageFitProgress& p) {
        std::fprintf(stderr, "cagefit: level %d/%d (%d px), round %d/%d, iteration %d, cost %.6g\n", p.level + 1,
                     p.levels, p.resolution, p.round + 1, p.rounds, p.iteration, p.cost);
      };
    const optim::CageFitResult r = optim::fit_cage_to_masks(scene, cage, cameras, masks, fo);
    write_mesh(out, r.fitted);
    nlohmann::json sheets = nlohmann::json::array();
    if (!deformed_path.empty() || !render_dir.empty()) {
      Gaussians g = scene;
      CageDeformer d(cage);
      d.bind(g);
      d.deform(r.fitted, g);
      if (!deformed_path.empty()) write_gaussians(deformed_path, g);
      if (!render_dir.empty()) sheets = write_sheets(render_dir, scene, g, cameras, sheet_names, masks, fo.raster);
    }
    double before = 0, after = 0;
    for (std::size_t v = 0; v < r.iou_after.size(); ++v) before += r.iou_before[v], after += r.iou_after[v];
    before /= double(r.iou_after.size()), after /= double(r.iou_after.size());
    if (!quiet)
      std::fprintf(stderr, "cagefit: %zu view(s) at %d px, mean IoU %.4f -> %.4f in %d iterations (%.1f s; %s) -> %s\n",
                   cameras.size(), fo.resolution, before, after, r.iterations, r.seconds, r.termination.c_str(),
                   out.c_str());
    if (!report_path.empty()) {
      nlohmann::json views = nlohmann::json::array();
      for (std::size_t v = 0; v < cameras.size(); ++v)
        views.push_back({{"camera", cameras[v].name}, {"iou_before", r.iou_before[v]}, {"iou_after", r.iou_after[v]}});
      std::size_t held = 0;
      for (bool f : fo.fixed) held += f;
      tools::write_report(report_path, {{"scene", scene_path},
                                        {"cage", cage_path},
                                        {"fitted", out},
                                        {"mode", sketch.empty() ? "masks" : "sketch"},
                                        {"resolution", fo.resolution},
                                        {"views", views},
                                        {"mean_iou_before", before},
                                        {"mean_iou_after", after},
                                        {"levels", tools::fit_levels_json(r)},
                                        {"iterations", r.iterations},
                                        {"solver", solver},
                                        {"boundary_weight", fo.boundary},
                                        {"termination", r.termination},
                                        {"arap_weight", fo.arap},
                                        {"arap_energy", r.arap_energy},
                                        {"laplacian_weight", fo.laplacian},
                                        {"inversion_weight", fo.inversion},
                                        {"det_j_min", r.det_min},
                                        {"det_j_max", r.det_max},
                                        {"fixed_vertices", held},
                                        {"sheets", sheets},
                                        {"seconds", r.seconds}});
    }
    return 0;
  });
}
