// nerfedit: a nested-cage edit file applied to a trained radiance field — before/after renders
// from the file's cameras, side-by-side sheets and a JSON report of the warp.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/radiance/edit.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/edit/apply.h>

#include <chrono>
#include <cstdio>
#include <optional>

#include "support/cli.h"
#include "support/html_report.h"
#include "support/memory_check.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/render.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

namespace {
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The edited field at animation time t: the warp, its occupancy grid and (with `grid`, --warp grid)
// its inverse grids.
struct Edited {
  FieldWarp warp;
  OccupancyGrid occ;
  double occupancy_s = 0, grid_s = 0;
  std::size_t left_box = 0;
};
std::unique_ptr<Edited> edited_field(const EditFile& spec, const NerfModel& m, double t, const InverseGridOptions* grid,
                                     bool quiet) {
  FieldWarp warp = edit_warp(spec, t);
  const auto t_occ = Clock::now();
  std::size_t left_box = 0;
  OccupancyGrid occ =
      tools::doing("marking the edited field's occupancy", [&] { return edited_occupancy(m, warp, &left_box); });
  if (left_box > 0 && !quiet)
    std::fprintf(stderr,
                 "nerfedit: warning: the edit moves %zu occupied cells (partly) out of the field's box at time %.3g; "
                 "what leaves the box is not drawn (train with a larger --box)\n",
                 left_box, t);
  const double occupancy_s = seconds_since(t_occ);
  const auto t_grid = Clock::now();
  if (grid) tools::doing("precomputing the inverse warp on a grid", [&] { warp.use_grid(*grid, &m, &occ); });
  return std::make_unique<Edited>(
      Edited{std::move(warp), std::move(occ), occupancy_s, seconds_since(t_grid), left_box});
}

// Each edit's figures for the report (samples pulled, moved, vacated, from the grid or exact,
// Newton iterations, det J, the grid's cells), said on stderr too, with a warning where the
// inverse failed or folded.
nlohmann::json edit_figures(const EditFile& spec, const FieldWarp& warp, bool quiet) {
  nlohmann::json edits = nlohmann::json::array();
  for (std::size_t k = 0; k < spec.edits.size(); ++k) {
    const EditEntry& e = spec.edits[k];
    const WarpStats s = warp.stats(k);
    const double exact = static_cast<double>(s.exact);
    nlohmann::json w = {{"samples_in_reach", s.pulled},
                        {"samples_moved", s.moved},
                        {"samples_vacated", s.vacated},
                        {"samples_from_grid", s.from_grid},
                        {"samples_polished", s.polished},
                        {"samples_solved_near_cages", s.solved},
                        {"samples_exact", s.exact},
                        {"newton_iterations_mean", exact > 0 ? double(s.iterations) / exact : 0.0},
                        {"newton_iterations_max", s.max_iterations},
                        {"non_converged", s.non_converged},
                        {"folded", s.folded}};
    double det_min = s.det_min, det_max = s.det_max;
    if (const NestedInverseGrid* g = warp.grid(k)) {
      const NestedInverseGrid::Stats& gs = g->stats();
      det_min = std::min(det_min, gs.det_min), det_max = std::max(det_max, gs.det_max);
      w["grid"] = {{"resolution", gs.resolution},
                   {"cells", gs.cells},
                   {"cells_needed", gs.cells_needed},
                   {"cells_interpolated", gs.cells_interpolated},
                   {"cells_polished", gs.cells_polished},
                   {"cells_surface", gs.cells_surface},
                   {"nodes_solved", gs.nodes_solved},
                   {"nodes_unconverged", gs.nodes_unconverged},
                   {"max_error_estimate", gs.max_error_estimate},
                   {"seconds", gs.seconds}};
    }
    w["det_j"] = {det_min, det_max};
    if (!quiet)
      std::fprintf(stderr,
                   "nerfedit: %s: %llu samples in reach, %llu moved, %llu vacated; %llu from the grid (%llu "
                   "polished, %llu solved next to the cages), %llu exact (%.2f Newton iterations each, max %llu, "
                   "%llu not converged); det J %.3g..%.3g\n",
                   e.where.c_str(), static_cast<unsigned long long>(s.pulled), static_cast<unsigned long long>(s.moved),
                   static_cast<unsigned long long>(s.vacated), static_cast<unsigned long long>(s.from_grid),
                   static_cast<unsigned long long>(s.polished), static_cast<unsigned long long>(s.solved),
                   static_cast<unsigned long long>(s.exact), exact > 0 ? double(s.iterations) / exact : 0.0,
                   static_cast<unsigned long long>(s.max_iterations), static_cast<unsigned long long>(s.non_converged),
                   det_min, det_max);
    if (s.non_converged + s.folded > 0 && !quiet)
      std::fprintf(
          stderr,
          "nerfedit: warning: %s: %llu samples found no inverse and %llu one where det J <= 0 (%.2g %% of those in "
          "reach): the edit squeezes or folds the space between its cages there (where it turns or moves the part "
          "against a nearby outer cage); a larger outer cage, a smaller edit or discrete mode avoids it\n",
          e.where.c_str(), static_cast<unsigned long long>(s.non_converged), static_cast<unsigned long long>(s.folded),
          100.0 * double(s.non_converged + s.folded) / double(std::max<std::uint64_t>(1, s.pulled)));
    edits.push_back({{"where", e.where},
                     {"name", e.name},
                     {"mode", e.options.mode == NestedMode::Continuous ? "continuous" : "discrete"},
                     {"coords", e.options.coords == Coords::Mvc ? "mvc" : "green"},
                     {"inner", e.inner_rule},
                     {"outer", e.outer_rule},
                     {"inner_vertices", e.inner.V.rows()},
                     {"outer_vertices", e.outer.V.rows()},
                     {"warp", w}});
  }
  return edits;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Apply a nested-cage edit file (\"splatdeform_edit\": 1) to a trained radiance field: renders before and after "
      "into OUT/before/, OUT/after/ and OUT/sheet_<view>.png."};
  std::string edit_path, out, report_path, frame_range, html_path;
  int threads = 0, grid_resolution = 96, frames_option = -1;
  double grid_tolerance = 1e-4;
  std::string warp_mode = "grid";
  bool quiet = false;
  app.add_option("edit", edit_path, "edit file (JSON; its scene must be a .ngp checkpoint from nerftrain)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", out, "output folder for the images")->required();
  app.add_option(
         "--warp", warp_mode,
         "grid: the inverse map precomputed on a grid, interpolated where smooth (default); exact: Newton per sample")
      ->check(CLI::IsMember({"grid", "exact"}));
  app.add_option("--warp-resolution", grid_resolution, "cells along each axis of the warp grid (default 96)")
      ->check(CLI::Range(2, 1024));
  app.add_option("--warp-tolerance", grid_tolerance,
                 "interpolate the warp grid only where its estimated error is below this fraction of the outer cage's "
                 "size (default 1e-4; finer cells are polished by Newton)")
      ->check(CLI::PositiveNumber);
  app.add_option("--frames", frames_option,
                 "render an animation of N frames from rest to the full edit into OUT/frames/ (overrides the file's "
                 "\"frames\")")
      ->check(CLI::Range(0, 100000));
  app.add_option(
      "--frame-range", frame_range,
      "render only frames A to B-1 of the animation (and no stills): shards a long animation across machines");
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_option("--html", html_path,
                 "write an offline before/after page here: the renders under a slider and the report's figures");
  tools::add_threads_option(app, threads);
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("nerfedit", argc, argv, app, [&]() -> int {
    const tools::ThreadLimit limit(threads);
    const auto t0 = Clock::now();
    if (!html_path.empty() && lower_extension(html_path) != ".html")
      throw InvalidInput("--html " + html_path + ": expected an .html file");
    // Auto inner cages are built around the field's occupied cells in their region.
    // (Loaded once: the field they need is the one rendered below.)
    std::optional<NerfModel> loaded;
    const SceneContent content = [&](const fs::path& scene, const Region& region) {
      if (scene.extension() != ".ngp")
        throw InvalidInput("scene: " + scene.string() + " is not a radiance-field checkpoint (.ngp from nerftrain)");
      if (!loaded) loaded.emplace(NerfModel::load(scene));
      return field_content(*loaded, region);
    };
    const EditFile spec = tools::doing("reading " + edit_path, [&] { return read_edit_file(edit_path, content); });
    if (spec.scene.extension() != ".ngp")
      throw InvalidInput(edit_path + ": scene: " + spec.scene.string() +
                         " is not a radiance-field checkpoint (.ngp from nerftrain)");
    if (!fs::exists(spec.scene)) throw InvalidInput(edit_path + ": scene: " + spec.scene.string() + ": no such file");
    const int frames = frames_option >= 0 ? frames_option : spec.frames;
    if (!frame_range.empty() && frames == 0)
      throw InvalidInput("--frame-range " + frame_range +
                         ": no animation (give --frames N or \"frames\" in the edit file)");
    const auto [first_frame, last_frame] = tools::parse_frame_range(frame_range, frames);
    const bool stills = frame_range.empty();  // a shard renders only its frames
    const NerfModel m =
        loaded ? std::move(*loaded)
               : tools::doing("loading " + spec.scene.string(), [&] { return NerfModel::load(spec.scene); });
    const std::vector<Camera> cams = edit_cameras(spec, occupied_points(m));
    tools::check_image_memory(cams,
                              spec.render.cameras ? spec.render.cameras->string() : edit_path + " render.cameras");
    tools::PathPlan paths;
    paths.read("edit file", edit_path);
    paths.read("scene", spec.scene);
    if (spec.render.cameras) paths.read("render.cameras", *spec.render.cameras);
    paths.write_views(out, tools::unique_frame_names(cams), stills, first_frame, last_frame);
    paths.write("--report", report_path);
    paths.write("--html", html_path);
    paths.check();

    const double t_read = seconds_since(t0);
    InverseGridOptions grid;
    grid.resolution = grid_resolution, grid.tolerance = grid_tolerance;
    auto edited_at = [&](double t) { return edited_field(spec, m, t, warp_mode == "grid" ? &grid : nullptr, quiet); };
    nlohmann::json frame_list = nlohmann::json::array();
    double frames_s = 0;
    std::unique_ptr<Edited> last_edit;
    if (frames > 0) {
      const auto t_frames = Clock::now();
      std::unique_ptr<Edited>& current = last_edit;
      frame_list = tools::render_frames(
          [&](int k) -> tools::FrameRenderer {
            current = edited_at(frame_time(k, frames));
            return [&](const Camera& c) {
              return m.render(c, spec.render.background, 0, &current->warp, &current->occ).rgb;
            };
          },
          cams, out, first_frame, last_frame, quiet);
      frames_s = seconds_since(t_frames);
      if (!quiet)
        std::fprintf(stderr, "nerfedit: frames %d to %d of %d in %s/frames (%.2f s)\n", first_frame, last_frame - 1,
                     frames, out.c_str(), frames_s);
    }
    // The full edit (stills and the report's figures); a shard has only its frames' (the last one's).
    std::unique_ptr<Edited> full = stills || !last_edit ? edited_at(1) : std::move(last_edit);
    const FieldWarp& warp = full->warp;
    const OccupancyGrid& occ = full->occ;
    const double occupancy_s = full->occupancy_s, grid_s = full->grid_s;
    double before_s = 0, after_s = 0;
    nlohmann::json views = nlohmann::json::array();
    if (stills)
      views = tools::render_before_after(
          [&](const Camera& c, bool after, std::uint64_t& covered) {
            const auto t = Clock::now();
            const NerfModel::Render r =
                after ? m.render(c, spec.render.background, 0, &warp, &occ) : m.render(c, spec.render.background);
            (after ? after_s : before_s) += seconds_since(t);
            covered = 0;
            for (float a : r.alpha) covered += a > 0.5f;
            return r.rgb;
          },
          cams, out, quiet);
    const nlohmann::json edits = edit_figures(spec, warp, quiet);
    if (!quiet && stills)
      std::fprintf(stderr, "nerfedit: %zu view(s) in %s; render %.2f s before, %.2f s after (warp %s%s)\n", cams.size(),
                   out.c_str(), before_s, after_s, warp_mode.c_str(),
                   warp_mode == "grid" ? (", grid " + std::to_string(grid_s).substr(0, 4) + " s").c_str() : "");
    const nlohmann::json report = {
        {"edit", edit_path},
        {"scene", spec.scene.string()},
        {"warp", warp_mode},
        {"edits", edits},
        {"occupancy",
         {{"canonical_occupied", m.occupancy().occupied_fraction()},
          {"edited_occupied", occ.occupied_fraction()},
          {"cells_leaving_the_box", full->left_box}}},
        {"seconds",
         {{"read", t_read},
          {"occupancy", occupancy_s},
          {"grid", grid_s},
          {"render_before", before_s},
          {"render_after", after_s},
          {"frames", frames_s}}},
        {"views", views},
        {"frames", {{"count", frames}, {"first", first_frame}, {"last", last_frame - 1}, {"rendered", frame_list}}}};
    if (!report_path.empty()) tools::write_report(report_path, report);
    if (!html_path.empty()) {
      tools::HtmlPage page;
      page.title = "nerfedit " + fs::path(edit_path).filename().string();
      page.figures = report;
      page.figures.erase("views");
      page.views = views;
      page.no_3d_reason =
          "the interactive view shows splat scenes; this is a radiance field (the renders above are its before and "
          "after)";
      std::string note;
      const std::uintmax_t bytes = tools::write_html_page(html_path, page, note);
      if (!quiet) std::fprintf(stderr, "nerfedit: before/after page %s (%.1f MB)\n", html_path.c_str(), bytes / 1e6);
    }
    return 0;
  });
}
