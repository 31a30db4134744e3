// cagefit: fit a cage to silhouettes — masks from several views, or one sketched mask for one
// view — so that the scene deformed by the fitted cage shows those outlines (sd::optim).
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/coords/binding.h>
#include <sd/core/coords/nested.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/json.h>
#include <sd/core/mesh/io.h>
#include <sd/optim/cage_fit.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/edit/apply.h>
#include <sd/splat/scene_io.h>

#include <cstdio>
#include <functional>
#include <optional>
#include <set>

#include "support/antialias.h"
#include "support/cli.h"
#include "support/fit.h"
#include "support/paths.h"
#include "support/report.h"
#include "support/view.h"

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

// The outline drawn over an image in magenta.
Image with_outline(Image im, const std::vector<std::uint8_t>& outline) {
  for (std::size_t p = 0; p < outline.size(); ++p)
    if (outline[p]) im.data[3 * p] = 1.0f, im.data[3 * p + 1] = 0.1f, im.data[3 * p + 2] = 0.9f;
  return im;
}

// A render of splats `g`.
Image render_splats(const Gaussians& g, const Camera& cam, const RasterOptions& o) {
  Rasterizer raster;
  RenderResult rr;
  raster.render(g, cam, o, rr);
  Image im(cam.width, cam.height, 3);
  im.data.assign(rr.rgb.begin(), rr.rgb.end());
  return im;
}

// Renders the scene at rest (false) or fitted (true) for a camera.
using SheetRender = std::function<Image(bool fitted, const Camera& cam)>;

// DIR/sheet_<name>.png per view: the scene at the start | the target mask | the fitted scene, the
// mask's outline over both renders, at 256 to 512 pixels along the longer side.
nlohmann::json write_sheets(const fs::path& dir, const SheetRender& render, const std::vector<Camera>& cameras,
                            const std::vector<std::string>& names, const std::vector<Image>& masks) {
  fs::create_directories(dir);
  nlohmann::json files = nlohmann::json::array();
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    const int side = std::max(cameras[v].width, cameras[v].height);
    const Camera cam = side > 512   ? scaled_camera(cameras[v], 512)
                       : side < 256 ? scaled_camera(cameras[v], 256)
                                    : cameras[v];
    const std::vector<float> m = resample_mask(masks[v], cam.width, cam.height);
    const std::vector<std::uint8_t> line = outline_of(m, cam.width, cam.height);
    Image mask(cam.width, cam.height, 3);
    for (std::size_t p = 0; p < m.size(); ++p)
      for (int c = 0; c < 3; ++c) mask.data[3 * p + c] = m[p];
    const fs::path path = dir / ("sheet_" + names[v] + ".png");
    write_image(path,
                side_by_side({with_outline(render(false, cam), line), mask, with_outline(render(true, cam), line)},
                             {"start", "target mask", "fitted"}));
    files.push_back(path.string());
  }
  return files;
}

// `p` as the edit file at `out` should name it: relative to its folder where one can be formed.
std::string path_from(const fs::path& out, const fs::path& p) {
  const fs::path base = fs::absolute(out).parent_path();
  const fs::path rel = fs::absolute(p).lexically_normal().lexically_relative(base);
  return rel.empty() ? fs::absolute(p).string() : rel.generic_string();
}

// The cage files of the fitted edit file `out`: OUT_STEM.edit<k>.{inner,outer,target}.obj.
fs::path edit_cage_path(const fs::path& out, std::size_t k, const char* what) {
  return out.parent_path() / (out.stem().string() + ".edit" + std::to_string(k) + "." + what + ".obj");
}

// The fitted edit file: every edit's cages as they were used (auto-built and box cages written
// out, so the file reproduces them exactly), the last edit's target the fitted cage. Scripted
// targets of the other edits become their edited cages (an animation then interpolates them
// linearly). Cage files first; the JSON last, atomically.
void write_fitted_edit(const fs::path& out, const fs::path& scene, const EditFile& spec, const Mesh& fitted) {
  nlohmann::json edits = nlohmann::json::array();
  for (std::size_t k = 0; k < spec.edits.size(); ++k) {
    const EditEntry& e = spec.edits[k];
    Mesh target = e.inner;
    target.V = k + 1 == spec.edits.size() ? fitted.V : e.target;
    write_mesh(edit_cage_path(out, k, "inner"), e.inner);
    write_mesh(edit_cage_path(out, k, "outer"), e.outer);
    write_mesh(edit_cage_path(out, k, "target"), target);
    edits.push_back({{"name", e.name},
                     {"inner", path_from(out, edit_cage_path(out, k, "inner"))},
                     {"outer", path_from(out, edit_cage_path(out, k, "outer"))},
                     {"target", path_from(out, edit_cage_path(out, k, "target"))},
                     {"mode", e.options.mode == NestedMode::Continuous ? "continuous" : "discrete"},
                     {"coords", e.options.coords == Coords::Mvc ? "mvc" : "green"}});
  }
  nlohmann::json render;
  const EditRender& r = spec.render;
  if (r.cameras)
    render["cameras"] = path_from(out, *r.cameras);
  else
    render["cameras"] = {{"orbit", r.orbit}, {"width", r.width}, {"height", r.height},
                         {"up", r.up},       {"fov", r.fov_deg}, {"elevation", r.elevation_deg}};
  render["background"] = r.background;
  const nlohmann::json j = {{"splatdeform_edit", 1},
                            {"scene", path_from(out, scene)},
                            {"edits", edits},
                            {"render", render},
                            {"frames", spec.frames}};
  write_file_atomic(out, j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
}
}  // namespace

// What cagefit was asked (the command line's options), and the fit it runs.
struct FitJob {
  std::string scene_path, cage_path, edit_path, masks_dir, cameras_path, sketch, view_name, out, deformed_path,
      report_path, render_dir;
  std::vector<std::string> fixed;
  CageFitOptions fo;
  std::string weights = "uniform", solver = "auto";
  int threads = 0, subdivisions = 0;
  bool quiet = false, from_rest = false;
  bool arap_given = false;  ///< --arap was given (else its default depends on the mode)
  tools::AntialiasFlags aa;

  int run();

 private:
  void check_options(bool field) const;
  std::vector<fs::path> plan_paths(std::vector<Camera>& cameras) const;
  nlohmann::json write_outputs(bool field, const std::optional<NerfModel>& model, const std::optional<EditFile>& spec,
                               const Gaussians& scene, const Mesh& cage, const Eigen::MatrixX3d& start, const Mesh& fit,
                               const std::vector<Camera>& cameras, const std::vector<Image>& masks) const;
};

// The options that go together, checked before anything is read.
void FitJob::check_options(bool field) const {
  if (masks_dir.empty() == sketch.empty()) throw InvalidInput("give either --masks DIR or --sketch FILE --view NAME");
  if (cage_path.empty() == edit_path.empty()) throw InvalidInput("give either --cage FILE or --edit FILE");
  if (field && edit_path.empty())
    throw InvalidInput(scene_path + ": a radiance field is fitted through a nested-cage edit: give --edit FILE");
  if (!edit_path.empty() && lower_extension(out) != ".json")
    throw InvalidInput("-o " + out + ": with --edit the output is the fitted edit file (.json)");
  if (!deformed_path.empty() && scene_format_name(deformed_path).empty())
    throw InvalidInput("--deformed " + deformed_path + ": expected a .ply, .compressed.ply, .spz or .splat file");
  if (field && !deformed_path.empty())
    throw InvalidInput("--deformed writes a splat scene: render the fitted edit of a radiance field with nerfedit");
  if (edit_path.empty() && from_rest) throw InvalidInput("--from-rest goes with --edit");
  if (!sketch.empty() && view_name.empty())
    throw InvalidInput("--sketch needs --view NAME (the camera it was drawn for)");
  if (sketch.empty() && !view_name.empty()) throw InvalidInput("--view goes with --sketch");
}

// The cameras (small: read first, they name the masks, which are inputs no output may replace),
// the masks' paths, and every path the fit reads and writes checked. Returns the masks' paths.
std::vector<fs::path> FitJob::plan_paths(std::vector<Camera>& cameras) const {
  // The cameras first (small): they name the masks, which are inputs no output may replace.
  cameras = read_camera_file(cameras_path);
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
  // A mask is resampled to its camera's size; one of another shape would be stretched, silently
  // misplacing every silhouette pixel, so it is refused (1 % of slack for rounded sizes).
  for (std::size_t k = 0; k < mask_paths.size(); ++k) {
    int w = 0, h = 0, channels = 0;
    read_image_size(mask_paths[k], w, h, channels);
    const double mask_aspect = static_cast<double>(w) / h,
                 camera_aspect = static_cast<double>(cameras[k].width) / cameras[k].height;
    if (std::abs(mask_aspect / camera_aspect - 1) > 0.01)
      throw InvalidInput(mask_paths[k].string() + ": the mask is " + std::to_string(w) + "x" + std::to_string(h) +
                         ", its camera '" + cameras[k].name + "' " + std::to_string(cameras[k].width) + "x" +
                         std::to_string(cameras[k].height) +
                         ": another aspect ratio (give a mask of the camera's shape)");
  }
  tools::PathPlan paths;
  paths.read("scene", scene_path);
  paths.read("--cage", cage_path);
  paths.read("--edit", edit_path);
  paths.read("--cameras", cameras_path);
  for (const fs::path& m : mask_paths) paths.read("mask", m);
  paths.write("-o", out);
  if (!edit_path.empty()) {
    // The fitted edit's cage files, one set per edit, must not replace what the edit file reads.
    // (Errors in the file are read_edit_file's to report, below.)
    nlohmann::json e;
    try {
      e = parse_json(read_text_file(edit_path, kMaxJsonBytes));
    } catch (const std::exception&) {
    }
    const std::size_t n = e.is_object() && e.contains("edits") && e["edits"].is_array() ? e["edits"].size() : 0;
    for (std::size_t k = 0; k < n; ++k) {
      for (const char* what : {"inner", "outer", "target"}) {
        const nlohmann::json& c = e["edits"][k];
        if (c.is_object() && c.contains(what) && c[what].is_string())
          paths.read(std::string("--edit ") + what + " cage",
                     fs::path(edit_path).parent_path() / c[what].get<std::string>());
        paths.write("-o cage", edit_cage_path(out, k, what));
      }
    }
  }
  paths.write("--deformed", deformed_path);
  paths.write("--report", report_path);
  if (!render_dir.empty())
    for (const std::string& n : tools::unique_frame_names(cameras))
      paths.write("--render-dir sheet", fs::path(render_dir) / ("sheet_" + n + ".png"));
  paths.check();
  return mask_paths;
}

// The fit's other outputs: the scene deformed by the fitted cage (--deformed) and the sheets of
// the start and the fit against the masks (--render-dir). Returns the sheets' figures.
nlohmann::json FitJob::write_outputs(bool field, const std::optional<NerfModel>& model,
                                     const std::optional<EditFile>& spec, const Gaussians& scene, const Mesh& cage,
                                     const Eigen::MatrixX3d& start, const Mesh& fit, const std::vector<Camera>& cameras,
                                     const std::vector<Image>& masks) const {
  nlohmann::json sheets = nlohmann::json::array();
  const std::vector<std::string> sheet_names = tools::unique_frame_names(cameras);
  RasterOptions o = fo.raster;
  o.background = {0.12f, 0.12f, 0.14f};
  if (field) {
    // The field's own renders through the edit at the start and fitted (nerfedit's warp).
    const tools::FieldView at_start(*model, tools::maps_with_last(*spec, start)),
        fitted(*model, tools::maps_with_last(*spec, fit.V));
    const SheetRender render = [&](bool f, const Camera& cam) {
      const tools::FieldView& v = f ? fitted : at_start;
      return model->render(cam, o.background, 0, &v.warp, &v.occupancy).rgb;
    };
    sheets = write_sheets(render_dir, render, cameras, sheet_names, masks);
  } else {
    // The scene as the start and the fit leave it.
    auto deformed = [&](const Eigen::MatrixX3d& V) {
      Gaussians g = scene;
      if (spec) {
        edit_gaussians(g, tools::maps_with_last(*spec, V));
      } else {
        Mesh t = cage;
        t.V = V;
        CageDeformer d(cage);
        d.bind(g);
        d.deform(t, g);
      }
      return g;
    };
    const Gaussians fitted = deformed(fit.V);
    if (!deformed_path.empty()) tools::write_scene(deformed_path, fitted, "cagefit", quiet);
    if (!render_dir.empty()) {
      const Gaussians at_start = deformed(start);
      const SheetRender render = [&](bool f, const Camera& cam) {
        return render_splats(f ? fitted : at_start, cam, o);
      };
      sheets = write_sheets(render_dir, render, cameras, sheet_names, masks);
    }
  }
  return sheets;
}

int FitJob::run() {
  const bool field = lower_extension(scene_path) == ".ngp";
  check_options(field);
  std::vector<Camera> cameras;
  const std::vector<fs::path> mask_paths = plan_paths(cameras);
  const tools::ThreadLimit limit(threads);
  // The scene: a splat scene, or a radiance field whose density stands in as Gaussians.
  std::optional<NerfModel> model;
  Gaussians scene;
  if (field)
    model.emplace(tools::doing("loading " + scene_path, [&] { return NerfModel::load(scene_path); }));
  else
    scene = tools::doing("reading " + scene_path, [&] { return read_gaussians(scene_path); });
  // With an edit: its last edit's inner cage is fitted, the earlier edits applied to the scene
  // first; the edit's map is linear in its inner cage's vertices (NestedCageMap::bind).
  std::optional<EditFile> spec;
  Mesh cage;
  Gaussians content;  // what the cage moves: the scene, or the field's density Gaussians
  std::optional<CageBinding> binding;
  if (!edit_path.empty()) {
    const SceneContent part = [&](const fs::path&, const Region& region) {
      return gaussians_in(field ? occupied_gaussians(*model) : scene, region);
    };
    spec = tools::doing("reading " + edit_path, [&] { return read_edit_file(edit_path, part); });
    const EditEntry& last = spec->edits.back();
    if (last.options.coords != Coords::Mvc)
      throw InvalidInput(edit_path + ": " + last.where +
                         ".coords: fitting an edit needs mean value coordinates (\"mvc\")");
    cage = last.inner;
    if (field && subdivisions == 0) subdivisions = tools::auto_subdivisions(*model, cameras, fo.resolution);
    content =
        field ? tools::doing("sampling the field's density", [&] { return density_gaussians(*model, subdivisions); })
              : scene;
    if (content.size() == 0) throw InvalidInput(scene_path + ": the field holds no density (no occupied cell)");
    if (spec->edits.size() > 1) {
      std::vector<NestedCageMap> earlier = edit_maps(*spec);
      earlier.pop_back();
      edit_gaussians(content, earlier);
    }
    const NestedCageMap rest_map(last.inner, last.inner.V, last.outer, last.options);
    binding =
        tools::doing("binding the scene to " + last.where, [&] { return rest_map.bind(content.means.cast<double>()); });
    if (!from_rest) fo.start = last.target;
  } else {
    cage = tools::doing("reading " + cage_path, [&] { return read_mesh(cage_path); });
    if (cage.F.rows() == 0) throw InvalidInput(cage_path + ": no faces");
    content = scene;
  }
  std::vector<Image> masks;
  for (const fs::path& m : mask_paths)
    masks.push_back(tools::doing("reading " + m.string(), [&] { return read_image(m); }));
  // ARAP: an edit's inner cage holds a part that moves mostly as a whole, and must stay a valid
  // edit (30: at 10 the creature's tail lift folded its cage; the head tilt fitted closer at 30
  // too); a sketch's single outline weighs less (3).
  if (!arap_given) fo.arap = !sketch.empty() ? 3 : !edit_path.empty() ? 30 : fo.arap;
  fo.solver = tools::parse_fit_solver(solver);
  fo.weights = weights == "cotangent" ? EdgeWeights::Cotangent : EdgeWeights::Uniform;
  // (A field's density Gaussians are rendered with mip-splatting's opacity compensation, which
  // keeps each one's footprint where the rasterizer's 0.3-pixel dilation outgrows it.)
  const tools::AntialiasChoice mip =
      tools::choose_antialiasing(aa, spec ? spec->render.antialiased : std::nullopt, scene, field);
  fo.raster.antialiased = mip.antialiased;
  if (!fixed.empty()) {
    fo.fixed.assign(static_cast<std::size_t>(cage.V.rows()), false);
    for (const std::string& r : fixed) {
      const std::vector<bool> s = select_region(cage, parse_region(r));
      for (std::size_t i = 0; i < s.size(); ++i) fo.fixed[i] = fo.fixed[i] || s[i];
    }
  }
  if (!quiet)
    fo.progress = [](const CageFitProgress& p) {
      std::fprintf(stderr, "cagefit: level %d/%d (%d px), round %d/%d, iteration %d, cost %.6g\n", p.level + 1,
                   p.levels, p.resolution, p.round + 1, p.rounds, p.iteration, p.cost);
    };
  // A field: its own renders through the edit are what the masks are matched with (the
  // density Gaussians give the Jacobians).
  if (field) fo.actual = tools::field_silhouettes(*model, *spec);
  // An edit's inner cage stays a valid edit (inside its outer cage, not crossing itself).
  if (spec) fo.valid = tools::valid_last_edit(*spec);
  const Eigen::MatrixX3d start = fo.start.size() ? fo.start : cage.V;
  const CageFitResult r = binding ? fit_cage_to_masks(content, cage, std::move(*binding), cameras, masks, fo)
                                  : fit_cage_to_masks(content, cage, cameras, masks, fo);
  if (spec) {
    tools::maps_with_last(*spec, r.fitted.V);  // checked before anything is written
    write_fitted_edit(out, scene_path, *spec, r.fitted);
  } else {
    write_mesh(out, r.fitted);
  }
  const nlohmann::json sheets = !deformed_path.empty() || !render_dir.empty()
                                    ? write_outputs(field, model, spec, scene, cage, start, r.fitted, cameras, masks)
                                    : nlohmann::json::array();
  auto mean = [](const std::vector<double>& x) {
    double m = 0;
    for (double t : x) m += t;
    return x.empty() ? 0.0 : m / double(x.size());
  };
  const double before = mean(r.iou_before), after = mean(r.iou_after);
  int cut = 0;
  for (const CageFitLevel& l : r.levels) cut += l.kept < 1;
  if (!quiet && cut)
    std::fprintf(stderr,
                 "cagefit: %d round(s) cut back to keep the inner cage a valid edit (inside its outer cage, not "
                 "crossing itself)\n",
                 cut);
  if (!quiet)
    std::fprintf(stderr, "cagefit: %zu view(s) at %d px, mean IoU %.4f -> %.4f%s in %d iterations (%.1f s; %s) -> %s\n",
                 cameras.size(), fo.resolution, before, after, field ? " (the field's renders)" : "", r.iterations,
                 r.seconds, r.termination.c_str(), out.c_str());
  if (!report_path.empty()) {
    nlohmann::json views = nlohmann::json::array();
    for (std::size_t v = 0; v < cameras.size(); ++v) {
      nlohmann::json j = {{"camera", cameras[v].name}, {"iou_before", r.iou_before[v]}, {"iou_after", r.iou_after[v]}};
      // (A field's fit works on its density as Gaussians: their IoU beside the field's own.)
      if (field)
        j["gaussians_iou_before"] = r.stand_in_iou_before[v], j["gaussians_iou_after"] = r.stand_in_iou_after[v];
      views.push_back(j);
    }
    std::size_t held = 0;
    for (bool f : fo.fixed) held += f;
    nlohmann::json report = {{"scene", scene_path},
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
                             {"render", mip.json()},
                             {"seconds", r.seconds}};
    if (spec) {
      report["cage"] = nullptr;
      report["edit"] = edit_path;
      report["fitted_edit"] = spec->edits.back().where;
      report["start"] = from_rest ? "rest" : "target";
      report["scene_kind"] = field ? "radiance field" : "splats";
      report["gaussians"] = content.size();
      if (field) report["field_subdivisions"] = subdivisions;
    }
    tools::write_report(report_path, report);
  }
  return 0;
}

int main(int argc, char** argv) {
  CLI::App app{
      "Fit a cage to silhouettes: the scene deformed by the fitted cage shows the masks' outlines.\n"
      "  cagefit scene.ply --cage cage.obj --masks DIR --cameras cameras.json -o fitted.obj\n"
      "  cagefit scene.ply --cage cage.obj --sketch outline.png --view NAME --cameras cameras.json -o fitted.obj\n"
      "  cagefit model.ngp --edit edit.json --masks DIR --cameras cameras.json -o fitted.json\n"
      "Masks: DIR/<camera name>.png for every camera (any 8-bit image of any size; its first channel at 128 or more is "
      "inside). The fitted cage keeps the input's vertex order and faces (a splatdeform --target). With --edit, the "
      "inner cage of the edit file's last edit is fitted (a splat scene or a radiance field, its density as "
      "Gaussians) and -o is the fitted edit file, for nerfedit or splatdeform --edit."};
  FitJob job;
  // (The options are declared on the job's fields.)
  std::string &scene_path = job.scene_path, &cage_path = job.cage_path, &edit_path = job.edit_path,
              &masks_dir = job.masks_dir, &cameras_path = job.cameras_path, &sketch = job.sketch,
              &view_name = job.view_name, &out = job.out, &deformed_path = job.deformed_path,
              &report_path = job.report_path, &render_dir = job.render_dir, &weights = job.weights,
              &solver = job.solver;
  std::vector<std::string>& fixed = job.fixed;
  CageFitOptions& fo = job.fo;
  int &threads = job.threads, &subdivisions = job.subdivisions;
  bool &quiet = job.quiet, &from_rest = job.from_rest;
  tools::AntialiasFlags& aa = job.aa;
  app.add_option("scene", scene_path,
                 "the scene at rest: a 3DGS scene (PLY or .splat), or with --edit a radiance field (.ngp)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--cage", cage_path, "its cage at rest (OBJ, PLY, OFF)")->check(CLI::ExistingFile);
  app.add_option("--edit", edit_path,
                 "instead of --cage: a nested-cage edit file; its last edit's inner cage is fitted (starting from "
                 "its target), the earlier edits applied first")
      ->check(CLI::ExistingFile);
  app.add_flag("--from-rest", from_rest, "with --edit: start from the rest inner cage, not the edit's target");
  app.add_option("--field-subdivisions", subdivisions,
                 "with a radiance field: its density sampled at N^3 points per occupied cell as Gaussians (default 0: "
                 "about a pixel each at --resolution, 1 to 4)")
      ->check(CLI::Range(0, 8));
  app.add_option("--masks", masks_dir, "folder of masks, one per camera")->check(CLI::ExistingDirectory);
  app.add_option("--cameras", cameras_path, "cameras.json or transforms.json of the masks")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--sketch", sketch, "one mask for one view (--view) instead of --masks")->check(CLI::ExistingFile);
  app.add_option("--view", view_name, "with --sketch: the camera it was drawn for (its name)");
  app.add_option("-o,--out", out,
                 "the fitted cage (OBJ keeps the vertex order); with --edit the fitted edit file (.json)")
      ->required();
  app.add_option("--deformed", deformed_path, "also write the scene deformed by the fitted cage");
  app.add_option("--fixed", fixed,
                 "vertices held where they are (a region as cageedit --region takes it); repeat to add");
  app.add_option(
         "--arap", fo.arap,
         "weight of the as-rigid-as-possible term (default 10; 30 with --edit; 3 with --sketch, where one view's "
         "data weighs less)")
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
  CLI::Option* huber =
      app.add_option("--huber", fo.huber, "Huber threshold on each pixel's alpha − mask (default 0: squares)")
          ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--cauchy", fo.cauchy,
         "instead of --huber: Cauchy scale on each pixel's alpha − mask, for masks with wrong parts (default 0: off)")
      ->check(CLI::NonNegativeNumber)
      ->excludes(huber);
  app.add_option(
         "--edge-weight", fo.edge_weight,
         "extra weight of the pixels on the masks' outlines: 1 + W·exp(−d²/2), d pixels to the outline (default 0)")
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
  app.add_option("--solver", solver,
                 "each step's linear solver: dense (normal Cholesky, exact), cg (conjugate gradients, inexact, no JᵀJ) "
                 "or auto (cg above 500 cage vertices or 5000 residual rows, dense below; default)")
      ->check(CLI::IsMember({"auto", "dense", "cg"}));
  app.add_option("--report", report_path, "write a JSON report here");
  tools::add_threads_option(app, threads);
  tools::add_antialias_options(app, aa);
  app.add_flag("-q,--quiet", quiet, "no progress lines");
  return tools::run_tool("cagefit", argc, argv, app, [&]() -> int {
    job.arap_given = app.count("--arap") > 0;
    return job.run();
  });
}
