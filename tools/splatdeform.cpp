// splatdeform: deform a 3DGS scene through a cage (the toolkit's main job), or build the cage
// to edit (--auto-cage N --export-cage cage.obj).
#include <sd/core/cage/verify.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/io.h>
#include <sd/splat/camera.h>
#include <sd/splat/deform.h>
#include <sd/splat/edit/apply.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>
#include <sd/splat/transport.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/LU>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

#include "support/antialias.h"
#include "support/cli.h"
#include "support/html_report.h"
#include "support/memory_check.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/render.h"
#include "support/report.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {
double since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

void write_html(const std::string& path, const tools::HtmlPage& page, bool quiet) {
  std::string note;
  const std::uintmax_t bytes = tools::write_html_page(path, page, note);
  if (!quiet)
    std::fprintf(stderr, "splatdeform: before/after page %s (%.1f MB)%s%s\n", path.c_str(), bytes / 1e6,
                 note.empty() ? "" : "; ", note.c_str());
}

}  // namespace

// splatdeform --edit: a nested-cage edit file's forward maps applied to a splat scene, with
// before/after renders and (frames > 0) an animation from rest to the full edit.
int edit_splats(const std::string& edit_path, std::string scene, const std::string& out_path,
                const std::string& render_dir, const std::string& report_path, int frames_option,
                const std::string& frame_range, int threads, const tools::AntialiasFlags& aa, bool cage_overlay,
                const std::string& html_path, bool quiet) {
  const auto t_all = std::chrono::steady_clock::now();
  // Auto inner cages are built around the scene's Gaussians in their region.
  // (Read once: the scene they need is the one edited below.)
  std::optional<Gaussians> loaded;
  const SceneContent content = [&](const fs::path& file_scene, const Region& region) {
    if (!loaded) loaded.emplace(read_gaussians(scene.empty() ? file_scene : fs::path(scene)));
    return gaussians_in(*loaded, region);
  };
  const EditFile spec = tools::doing("reading " + edit_path, [&] { return read_edit_file(edit_path, content); });
  if (scene.empty()) scene = spec.scene.string();
  if (!is_scene_path(scene))
    throw InvalidInput(edit_path + ": scene: " + scene +
                       " is not a splat scene (.ply, .spz, .sog, .splat); fields are edited with nerfedit");
  if (!fs::exists(scene)) throw InvalidInput(edit_path + ": scene: " + scene + ": no such file");
  const int frames = frames_option >= 0 ? frames_option : spec.frames;
  if (!frame_range.empty() && frames == 0)
    throw InvalidInput("--frame-range " + frame_range +
                       ": no animation (give --frames N or \"frames\" in the edit file)");
  const auto [first_frame, last_frame] = tools::parse_frame_range(frame_range, frames);
  if (frames > 0 && render_dir.empty())
    throw InvalidInput("an animation (frames > 0) needs --render-dir DIR for its frames");
  const bool shard = !frame_range.empty();  // renders only its frames: no scene written, no stills
  if (out_path.empty() && !shard) throw InvalidInput("--edit needs -o OUT (.ply, .compressed.ply, .spz or .splat)");
  if (!out_path.empty() && scene_format_name(out_path).empty())
    throw InvalidInput("-o " + out_path + ": expected a .ply, .compressed.ply, .spz or .splat file");
  std::vector<Camera> file_cams;
  if (!render_dir.empty() && spec.render.cameras) file_cams = read_camera_file(*spec.render.cameras);
  if (!render_dir.empty()) {
    // Before the scene is written: a render that cannot fit is refused now, not after the output.
    std::vector<Camera> sizes = file_cams;
    if (!spec.render.cameras) {
      sizes.emplace_back();
      sizes.back().width = spec.render.width, sizes.back().height = spec.render.height;
    }
    tools::check_image_memory(sizes, spec.render.cameras ? spec.render.cameras->string() : edit_path + ": render", 128);
  }
  {
    tools::PathPlan paths;
    paths.read("edit file", edit_path);
    paths.read("scene", scene);
    if (spec.render.cameras) paths.read("render.cameras", *spec.render.cameras);
    if (!out_path.empty()) paths.write("-o", out_path);
    paths.write("--report", report_path);
    paths.write("--html", html_path);
    if (!render_dir.empty())
      paths.write_views(
          render_dir,
          spec.render.cameras ? tools::unique_frame_names(file_cams) : tools::orbit_frame_names(spec.render.orbit),
          !shard, first_frame, last_frame);
    paths.check();
  }
  const Gaussians before =
      loaded ? std::move(*loaded) : tools::doing("reading " + scene, [&] { return read_gaussians(scene); });
  Gaussians g = before;
  const tools::AntialiasChoice mip = tools::choose_antialiasing(aa, spec.render.antialiased, before);
  const std::vector<EditStep> maps = edit_chain(spec);
  const auto t_deform = std::chrono::steady_clock::now();
  DeformStats st;
  {
    tools::Progress bar("edit", static_cast<std::size_t>(g.size()), quiet, "Gaussians");
    st = edit_gaussians(g, maps, [&](std::size_t done, std::size_t) { bar.update(done); });
    bar.finish();
  }
  const double deform_s = since(t_deform);
  std::optional<WriteSummary> written;
  if (!out_path.empty()) written = tools::write_scene(out_path, g, "splatdeform", quiet);
  if (!quiet)
    std::fprintf(
        stderr,
        "splatdeform: %zu edit(s) on %lld Gaussians: %zu moved, %zu inverted, det J in [%.3g, %.3g]; %.2f s%s%s\n",
        spec.edits.size(), static_cast<long long>(g.size()), st.moved, st.inverted, st.det_min, st.det_max, deform_s,
        out_path.empty() ? "" : " -> ", out_path.c_str());
  nlohmann::json views = nlohmann::json::array(), frame_list = nlohmann::json::array();
  std::optional<Camera> first_camera;
  double frames_s = 0;
  if (!render_dir.empty()) {
    std::vector<Camera> cams = file_cams;
    if (!spec.render.cameras) {
      Gaussians::RowsX3f both(before.size() + g.size(), 3);
      both << before.means, g.means;
      cams = orbit_cameras(both, spec.render.orbit_options());
    }
    RasterOptions ro;
    ro.background = spec.render.background;
    ro.threads = threads;
    ro.antialiased = mip.antialiased;
    std::vector<std::pair<Mesh, Mesh>> overlay;
    if (cage_overlay)
      for (const EditEntry& e : spec.edits) {
        Mesh edited = e.inner;
        edited.V = e.target;
        overlay.emplace_back(e.inner, std::move(edited));
      }
    if (!shard) views = tools::render_before_after(before, g, cams, render_dir, ro, quiet, overlay);
    if (!cams.empty()) first_camera = cams.front();
    if (frames > 0) {
      const auto t_frames = std::chrono::steady_clock::now();
      Rasterizer rasterizer;
      RenderResult out;
      Gaussians frame;
      frame_list = tools::render_frames(
          [&](int k) -> tools::FrameRenderer {
            frame = before;
            edit_gaussians(frame, edit_chain(spec, frame_time(k, frames)));
            return [&](const Camera& c) {
              rasterizer.render(frame, c, ro, out);
              return out.rgb_image();
            };
          },
          cams, render_dir, first_frame, last_frame, quiet);
      frames_s = since(t_frames);
      if (!quiet)
        std::fprintf(stderr, "splatdeform: frames %d to %d of %d in %s/frames (%.2f s)\n", first_frame, last_frame - 1,
                     frames, render_dir.c_str(), frames_s);
    }
  }
  const nlohmann::json report = {
      {"edit", edit_path},
      {"scene", scene},
      {"output", out_path},
      {"written", written ? nlohmann::json(*written) : nlohmann::json()},
      {"edits", spec.edits.size()},
      {"gaussians", g.size()},
      {"moved", st.moved},
      {"inverted", st.inverted},
      {"det_min", st.det_min},
      {"det_max", st.det_max},
      {"render", mip.json()},
      {"seconds", {{"deform", deform_s}, {"frames", frames_s}, {"total", since(t_all)}}},
      {"views", views},
      {"frames", {{"count", frames}, {"first", first_frame}, {"last", last_frame - 1}, {"rendered", frame_list}}}};
  if (!report_path.empty()) tools::write_report(report_path, report);
  if (!html_path.empty()) {
    tools::HtmlPage page;
    page.title = "splatdeform --edit " + fs::path(edit_path).filename().string();
    page.figures = report;
    page.figures.erase("views");
    page.views = views;
    page.before = &before, page.after = &g;
    for (const EditEntry& e : spec.edits) {
      Mesh edited = e.inner;
      edited.V = e.target;
      page.cages_before.push_back(e.inner);
      page.cages_after.push_back(std::move(edited));
    }
    if (first_camera) page.camera = &*first_camera;
    write_html(html_path, page, quiet);
  }
  return 0;
}

// The lattice's nodes as an OBJ: "v" lines in node order (i fastest, then j, then k) and "l"
// lines along the lattice's rows, so Blender shows it and cageedit moves its nodes.
void write_lattice_obj(const fs::path& path, const Lattice& L) {
  std::ostringstream o;
  o.precision(17);
  o << "# splatdeform lattice " << L.n.x() << " " << L.n.y() << " " << L.n.z() << " box " << L.lo.x() << " " << L.lo.y()
    << " " << L.lo.z() << " " << L.hi.x() << " " << L.hi.y() << " " << L.hi.z() << "\n";
  const Eigen::MatrixX3d P = L.rest_nodes();
  for (Eigen::Index i = 0; i < P.rows(); ++i) o << "v " << P(i, 0) << " " << P(i, 1) << " " << P(i, 2) << "\n";
  for (int k = 0; k < L.n.z(); ++k)
    for (int j = 0; j < L.n.y(); ++j)
      for (int i = 0; i < L.n.x(); ++i) {
        const Eigen::Index v = L.index(i, j, k) + 1;
        if (i + 1 < L.n.x()) o << "l " << v << " " << L.index(i + 1, j, k) + 1 << "\n";
        if (j + 1 < L.n.y()) o << "l " << v << " " << L.index(i, j + 1, k) + 1 << "\n";
        if (k + 1 < L.n.z()) o << "l " << v << " " << L.index(i, j, k + 1) + 1 << "\n";
      }
  write_file_atomic(path, o.str());
}

// splatdeform --lattice: a regular control lattice over the scene's robust bounds (or --lattice-box)
// as the deformation basis; --export-lattice writes its rest nodes, --lattice-target reads the moved ones.
struct LatticeJob {
  std::string scene, spec, box, basis = "trilinear", export_path, target_path, out_path, render_dir, report_path,
                                html_path;
  std::string background = "white", cameras_path;
  int orbit = 0, threads = 0;
  tools::ViewOptions view;
  tools::AntialiasFlags aa;
  bool quiet = false;
};

int lattice_deform(const LatticeJob& job) {
  const auto t_all = std::chrono::steady_clock::now();
  const Eigen::Vector3d nd = tools::parse_vec3(job.spec, "--lattice");
  Eigen::Vector3i n;
  for (int a = 0; a < 3; ++a) {
    if (nd(a) != std::round(nd(a))) throw InvalidInput("--lattice " + job.spec + ": node counts must be whole numbers");
    n(a) = static_cast<int>(nd(a));
  }
  if (job.export_path.empty() == job.target_path.empty())
    throw InvalidInput(
        "--lattice needs --export-lattice FILE (write its nodes to edit) or --lattice-target FILE (the moved nodes)");
  if (!job.target_path.empty() && job.out_path.empty()) throw InvalidInput("--lattice-target needs -o OUT");
  if (!job.out_path.empty() && scene_format_name(job.out_path).empty())
    throw InvalidInput("-o " + job.out_path + ": expected a .ply, .compressed.ply, .spz or .splat file");
  const bool render = !job.render_dir.empty();
  if (!job.html_path.empty() && !render)
    throw InvalidInput("--html shows the before/after renders: give --render-dir DIR");
  // The cameras are read now: their names are the render images' (an orbit's are known).
  std::vector<Camera> file_cams;
  if (render && job.export_path.empty() && !job.cameras_path.empty()) {
    file_cams = read_camera_file(job.cameras_path);
    tools::check_image_memory(file_cams, job.cameras_path, 128);  // before and after, and the sheet
  }
  {
    tools::PathPlan paths;
    paths.read("scene", job.scene);
    paths.read("--lattice-target", job.target_path);
    paths.read("--cameras", job.cameras_path);
    paths.write("--export-lattice", job.export_path);
    paths.write("-o", job.out_path);
    paths.write("--report", job.report_path);
    paths.write("--html", job.html_path);
    if (render && job.export_path.empty())
      paths.write_views(job.render_dir,
                        file_cams.empty() ? tools::orbit_frame_names(job.orbit > 0 ? job.orbit : 4)
                                          : tools::unique_frame_names(file_cams),
                        true);
    paths.check();
  }
  const Gaussians before = tools::doing("reading " + job.scene, [&] { return read_gaussians(job.scene); });
  Lattice L;
  if (!job.box.empty()) {
    const std::vector<double> b = tools::parse_numbers(job.box, "--lattice-box");
    if (b.size() != 6) throw InvalidInput("--lattice-box " + job.box + ": expected x0,y0,z0,x1,y1,z1");
    L.n = n, L.lo = Eigen::Vector3d(b[0], b[1], b[2]), L.hi = Eigen::Vector3d(b[3], b[4], b[5]);
  } else {
    L = robust_lattice(before, n);
  }
  check_lattice(L, "--lattice");
  const LatticeBasis basis = job.basis == "bernstein" ? LatticeBasis::Bernstein : LatticeBasis::Trilinear;
  nlohmann::json report = {{"scene", job.scene},
                           {"lattice",
                            {{"nodes", {n.x(), n.y(), n.z()}},
                             {"box", {L.lo.x(), L.lo.y(), L.lo.z(), L.hi.x(), L.hi.y(), L.hi.z()}},
                             {"box_from", job.box.empty() ? "robust bounds" : "--lattice-box"},
                             {"basis", job.basis}}}};
  if (!job.export_path.empty()) {
    write_lattice_obj(job.export_path, L);
    if (!job.quiet)
      std::fprintf(stderr,
                   "splatdeform: lattice %dx%dx%d (%lld nodes) over [%.4g, %.4g, %.4g] - [%.4g, %.4g, %.4g] -> %s\n",
                   n.x(), n.y(), n.z(), static_cast<long long>(L.nodes()), L.lo.x(), L.lo.y(), L.lo.z(), L.hi.x(),
                   L.hi.y(), L.hi.z(), job.export_path.c_str());
    report["exported"] = job.export_path;
    if (!job.report_path.empty()) tools::write_report(job.report_path, report);
    return 0;
  }
  const Mesh moved = tools::doing("reading " + job.target_path, [&] { return read_mesh(job.target_path); });
  if (moved.V.rows() != L.nodes())
    throw InvalidInput(job.target_path + ": " + std::to_string(moved.V.rows()) + " nodes, the " + job.spec +
                       " lattice has " + std::to_string(L.nodes()) +
                       " (give the same --lattice and --lattice-box it was exported with)");
  Gaussians g = before;
  DeformStats st;
  {
    tools::Progress bar("deform", static_cast<std::size_t>(g.size()), job.quiet, "Gaussians");
    st = deform_gaussians_lattice(g, L, moved.V, basis, [&](std::size_t done, std::size_t) { bar.update(done); });
    bar.finish();
  }
  const WriteSummary written = tools::write_scene(job.out_path, g, "splatdeform", job.quiet);
  if (!job.quiet)
    std::fprintf(stderr,
                 "splatdeform: %zu Gaussians (%zu inside the lattice, %zu moved, %zu inverted), det J in [%.3g, %.3g], "
                 "max move %.4g; %.2f s -> %s\n",
                 st.gaussians, st.inside, st.moved, st.inverted, st.det_min, st.det_max, st.displacement_max,
                 st.seconds, job.out_path.c_str());
  report.update(nlohmann::json(st));
  report["lattice_target"] = job.target_path;
  report["output"] = job.out_path;
  report["written"] = written;
  nlohmann::json views = nlohmann::json::array();
  std::optional<Camera> first_camera;
  if (render) {
    Gaussians::RowsX3f both(before.size() + g.size(), 3);
    both << before.means, g.means;
    const std::vector<Camera> cams =
        job.cameras_path.empty() ? orbit_cameras(both, tools::orbit_options(job.view, job.orbit > 0 ? job.orbit : 4))
                                 : file_cams;
    RasterOptions ro;
    ro.background = tools::parse_rgb(job.background);
    ro.threads = job.threads;
    const tools::AntialiasChoice mip = tools::choose_antialiasing(job.aa, std::nullopt, g);
    ro.antialiased = mip.antialiased;
    report["render"] = mip.json();
    views = tools::render_before_after(before, g, cams, job.render_dir, ro, job.quiet, {});
    if (!cams.empty()) first_camera = cams.front();
  }
  report["seconds"] = {{"deform", st.seconds}, {"total", since(t_all)}};
  if (!job.report_path.empty()) tools::write_report(job.report_path, report);
  if (!job.html_path.empty()) {
    tools::HtmlPage page;
    page.title = "splatdeform " + fs::path(job.scene).filename().string() + " through the lattice " +
                 fs::path(job.target_path).filename().string();
    page.figures = report;
    page.views = views;
    page.before = &before, page.after = &g;
    if (first_camera) page.camera = &*first_camera;
    write_html(job.html_path, page, job.quiet);
  }
  return 0;
}

// splatdeform with a cage: build one (--auto-cage) or deform through one (--cage, --target).
struct CageJob {
  std::string scene, cage_path, target_path, out_path, export_cage, outside, jacobian, coords;
  std::string cameras_path, render_dir, background, bind_cache, report_path, html_path;
  int auto_cage = 0, orbit = 0, threads = 0;
  double axis_step = 0.5, memory_gib = 4.0;
  tools::ViewOptions view;
  tools::AntialiasFlags aa;
  SplatProxyOptions spo;
  bool cage_overlay = false, quiet = false;
  std::string binding = "grid";  // --binding
  GridBindingOptions grid;       // --grid-cells, --tolerance

  int build_cage() const;
  int deform() const;
};

// splatdeform --auto-cage N --export-cage FILE: the scene's cage, built to be edited.
int CageJob::build_cage() const {
  const auto t_all = std::chrono::steady_clock::now();
  nlohmann::json report = {{"scene", scene}};
  if (export_cage.empty()) throw InvalidInput("--auto-cage needs --export-cage FILE to write the cage to");
  tools::PathPlan paths;
  paths.read("scene", scene);
  paths.write("--export-cage", export_cage);
  paths.write("--report", report_path);
  paths.check();
  const Gaussians g = read_gaussians(scene);
  SplatCageOptions co;
  co.cage.simplify.target_vertices = auto_cage;
  co.cage.name = scene;
  co.proxy = spo;
  std::unique_ptr<tools::Progress> bar;
  co.cage.simplify.progress = [&](std::size_t done, std::size_t total) {
    if (!bar) bar = std::make_unique<tools::Progress>("cage", total, quiet, "edges");
    bar->update(done);
  };
  const SplatCage c = build_splat_cage(g, co);
  if (bar) bar->finish();
  write_mesh(export_cage, c.cage);
  if (!quiet && c.gaussians_outside > 0)
    std::fprintf(stderr,
                 "splatdeform: %zu Gaussians (%.2f %% of the opacity mass) left outside the cage: floaters, fringe "
                 "and faint ones (--outside keep leaves them as they are when deforming)\n",
                 c.gaussians_outside, 100 * c.opacity_outside);
  if (!quiet)
    std::fprintf(stderr,
                 "splatdeform: %lld-vertex cage (%lld faces) for %lld Gaussians in %.1f s -> %s\n"
                 "  edit it (Blender: import, move vertices only, export OBJ with 'Keep Vertex Order' /"
                 " triangulated), then:\n  splatdeform %s --cage %s --target edit.obj -o deformed.ply --render-dir "
                 "renders\n",
                 static_cast<long long>(c.cage.V.rows()), static_cast<long long>(c.cage.F.rows()),
                 static_cast<long long>(g.size()), c.seconds, export_cage.c_str(), scene.c_str(), export_cage.c_str());
  report["auto_cage"] = {{"file", export_cage},
                         {"vertices", c.cage.V.rows()},
                         {"faces", c.cage.F.rows()},
                         {"stop_reason", c.simplify.stop_reason},
                         {"proxy_selected_gaussians", c.splat_proxy.selected},
                         {"proxy_small_components_removed", c.splat_proxy.components_small},
                         {"centres_outside", c.points_outside},
                         {"gaussians_outside", c.gaussians_outside},
                         {"opacity_outside", c.opacity_outside},
                         {"proxy_fringe_left_out", c.splat_proxy.fringe},
                         {"proxy_sparse_left_out", c.splat_proxy.sparse},
                         {"proxy_vertices", c.splat_proxy.surface_vertices},
                         {"proxy_surface_coarsening", c.splat_proxy.coarsen},
                         {"proxy_vertex_budget", c.splat_proxy.vertex_budget},
                         {"tighten_moves", c.tighten_moves},
                         {"seconds", c.seconds}};
  report["seconds"] = since(t_all);
  if (!report_path.empty()) tools::write_report(report_path, report);
  return 0;
}

// splatdeform scene --cage C --target T -o OUT: the main job, with before/after renders.
int CageJob::deform() const {
  const auto t_all = std::chrono::steady_clock::now();
  nlohmann::json report = {{"scene", scene}};
  if (cage_path.empty() || target_path.empty() || out_path.empty())
    throw InvalidInput("give --cage FILE --target FILE -o OUT (or --auto-cage N --export-cage FILE)");
  if (scene_format_name(out_path).empty())
    throw InvalidInput("-o " + out_path + ": expected a .ply, .compressed.ply, .spz or .splat file");
  const bool render = !render_dir.empty() || orbit > 0 || !cameras_path.empty();
  if (render && render_dir.empty()) throw InvalidInput("--cameras/--orbit need --render-dir DIR for the images");
  const std::array<float, 3> bg = tools::parse_rgb(background);
  // Every input checked and every output path known before anything is written: the cameras
  // are read now (an orbit's are made after the deformation, but their names are known).
  std::vector<Camera> file_cams;
  if (!cameras_path.empty()) file_cams = read_camera_file(cameras_path);
  tools::check_image_memory(file_cams, cameras_path, 128);  // before and after, and the sheet
  {
    tools::PathPlan paths;
    paths.read("scene", scene);
    paths.read("--cage", cage_path);
    paths.read("--target", target_path);
    paths.read("--cameras", cameras_path);
    const bool cache_exists = !bind_cache.empty() && fs::exists(bind_cache);
    if (cache_exists) paths.read("--bind-cache", bind_cache);
    paths.write("-o", out_path);
    paths.write("--report", report_path);
    paths.write("--html", html_path);
    if (!cache_exists) paths.write("--bind-cache", bind_cache);
    if (render) {
      paths.write_views(render_dir,
                        !cameras_path.empty() ? tools::unique_frame_names(file_cams)
                                              : tools::orbit_frame_names(orbit > 0 ? orbit : 4),
                        true);
      if (cameras_path.empty()) paths.write("the orbit's cameras.json", fs::path(render_dir) / "cameras.json");
    }
    paths.check();
  }

  const auto t_load = std::chrono::steady_clock::now();
  Gaussians g = tools::doing("reading " + scene, [&] { return read_gaussians(scene); });
  const Mesh cage = tools::doing("reading " + cage_path, [&] { return read_mesh(cage_path); }),
             target = tools::doing("reading " + target_path, [&] { return read_mesh(target_path); });
  const double load_s = since(t_load);
  // The rest cage must be a simple surface (refused by the coordinates otherwise); an edit may
  // push parts of the target through each other: allowed, and said.
  const std::optional<std::pair<int, int>> target_crossing = first_self_intersection(target);
  if (target_crossing && !quiet)
    std::fprintf(stderr,
                 "splatdeform: note: %s intersects itself (faces %d and %d): the parts that pass through each other "
                 "deform as told\n",
                 target_path.c_str(), target_crossing->first, target_crossing->second);
  report["target_self_intersection"] =
      target_crossing ? nlohmann::json{target_crossing->first, target_crossing->second} : nlohmann::json(nullptr);
  std::optional<Gaussians> before;
  if (render) before = g;

  DeformOptions o;
  o.outside = outside == "keep" ? Outside::Keep : outside == "deform" ? Outside::Deform : Outside::Drop;
  o.jacobian = jacobian == "exact" ? JacobianMode::Exact : JacobianMode::Sampled;
  o.coords = coords == "green" ? Coords::Green : Coords::Mvc;
  o.axis_step = axis_step;
  o.memory_limit = static_cast<std::size_t>(memory_gib * double(1u << 30));
  o.bind_cache = bind_cache;
  o.binding = binding == "grid" ? BindingKind::Grid : BindingKind::Exact;
  o.grid = grid;
  o.cage_name = cage_path;
  o.target_name = target_path;
  const char* label = o.jacobian == JacobianMode::Sampled             ? "deform"
                      : !bind_cache.empty() && fs::exists(bind_cache) ? "read binding"
                                                                      : "bind";
  tools::Progress bar(label, static_cast<std::size_t>(g.size()), quiet, "Gaussians");
  o.progress = [&](std::size_t done, std::size_t) { bar.update(done); };
  const DeformStats st = tools::doing("deforming " + std::to_string(g.size()) + " Gaussians through " + cage_path,
                                      [&] { return deform_gaussians(g, cage, target, o); });
  bar.finish();

  const auto t_write = std::chrono::steady_clock::now();
  const WriteSummary written = tools::write_scene(out_path, g, "splatdeform", quiet);
  const double write_s = since(t_write);
  if (!quiet)
    std::fprintf(stderr,
                 "splatdeform: %zu Gaussians (%zu inside the cage, %zu moved, %zu dropped, %zu inverted), det J in "
                 "[%.3g, %.3g], max move %.4g; %.1f s (binding %.1f s%s) -> %s\n",
                 st.gaussians, st.inside, st.moved, st.dropped, st.inverted, st.det_min, st.det_max,
                 st.displacement_max, st.seconds, st.bind_seconds,
                 st.cache_read      ? ", from cache"
                 : st.cache_written ? ", cached"
                                    : "",
                 out_path.c_str());
  if (!quiet && st.grid)
    std::fprintf(stderr,
                 "splatdeform: grid binding: %zu nodes (cell %.3g), %zu Gaussians interpolated, %zu exact; estimated "
                 "errors <= %.2g of the cage diagonal, %.2g relative in J; %.1f MiB\n",
                 st.grid_stats.nodes, st.grid_stats.cell_size, st.grid_stats.points_interpolated,
                 st.grid_stats.points_exact, st.grid_stats.max_position_error, st.grid_stats.max_jacobian_error,
                 static_cast<double>(st.grid_stats.bytes) / double(1u << 20));

  nlohmann::json frames = nlohmann::json::array();
  std::optional<Camera> first_camera;
  double render_s = 0;
  if (render) {
    const auto t_render = std::chrono::steady_clock::now();
    std::vector<Camera> cams;
    if (!cameras_path.empty()) {
      cams = file_cams;
    } else {
      // One orbit framing both states, so before and after are directly comparable.
      Gaussians::RowsX3f both(before->size() + g.size(), 3);
      both << before->means, g.means;
      cams = orbit_cameras(both, tools::orbit_options(view, orbit > 0 ? orbit : 4));
    }
    RasterOptions ro;
    ro.background = bg;
    ro.threads = threads;
    const tools::AntialiasChoice mip = tools::choose_antialiasing(aa, std::nullopt, g);
    ro.antialiased = mip.antialiased;
    report["render"] = mip.json();
    std::vector<std::pair<Mesh, Mesh>> overlay;
    if (cage_overlay) overlay.emplace_back(cage, target);
    frames = tools::render_before_after(*before, g, cams, render_dir, ro, quiet, overlay);
    if (!cams.empty()) first_camera = cams.front();
    const fs::path dir(render_dir);
    if (orbit > 0 || cameras_path.empty()) write_cameras_json(dir / "cameras.json", cams);
    render_s = since(t_render);
    if (!quiet) std::fprintf(stderr, "splatdeform: %zu before/after sheets in %s\n", cams.size(), render_dir.c_str());
  }

  report["cage"] = cage_path;
  report["target"] = target_path;
  report["output"] = out_path;
  report["written"] = written;
  report["cage_vertices"] = cage.V.rows();
  report["cage_faces"] = cage.F.rows();
  report["coords"] = coords;
  report["jacobian"] = jacobian;
  report["outside"] = outside;
  report.update(nlohmann::json(st));
  report["sh_degree"] = g.sh_degree;
  report["binding"] = {{"bytes", st.binding_bytes},
                       {"chunks", st.chunks},
                       {"cache", bind_cache.empty() ? nlohmann::json(nullptr) : nlohmann::json(bind_cache)},
                       {"cache_read", st.cache_read},
                       {"cache_written", st.cache_written},
                       {"seconds", st.bind_seconds},
                       {"kind", st.grid ? "grid" : "exact"}};
  if (st.grid) {
    report["binding"]["grid"] = st.grid_stats;
    report["binding"]["grid"]["position_tolerance"] = grid.position_tolerance;
    report["binding"]["grid"]["jacobian_tolerance"] = grid.jacobian_tolerance;
  }
  report["seconds"] = {
      {"load", load_s}, {"deform", st.seconds}, {"write", write_s}, {"render", render_s}, {"total", since(t_all)}};
  if (render) report["frames"] = frames;
  if (!report_path.empty()) tools::write_report(report_path, report);
  if (!html_path.empty()) {
    tools::HtmlPage page;
    page.title =
        "splatdeform " + fs::path(scene).filename().string() + " through " + fs::path(target_path).filename().string();
    page.figures = report;
    page.figures.erase("frames");
    page.views = frames;
    page.before = &*before, page.after = &g;
    page.cages_before = {cage};
    page.cages_after = {target};
    if (first_camera) page.camera = &*first_camera;
    write_html(html_path, page, quiet);
  }
  return 0;
}

int main(int argc, char** argv) {
  CLI::App app{
      "Deform a 3DGS scene through a cage: centres by mean value (or Green) coordinates, covariances by the "
      "Jacobian of the cage map (Σ' = J Σ Jᵀ), view-dependent colour (SH) rotated with the geometry.\n"
      "  splatdeform scene.ply --cage cage.obj --target edit.obj -o out.ply [--render-dir DIR]\n"
      "  splatdeform scene.ply --auto-cage 300 --export-cage cage.obj      (build a cage to edit)"};
  std::string scene, cage_path, target_path, out_path, export_cage, outside = "keep", jacobian = "exact",
                                                                    coords = "mvc";
  std::string cameras_path, render_dir, background = "white", bind_cache, report_path;
  int auto_cage = 0, orbit = 0, threads = 0;
  double axis_step = 0.5, memory_gib = 4.0;
  tools::ViewOptions view;
  bool quiet = false;
  SplatProxyOptions spo;
  std::string edit_path, frame_range;
  int frames = -1;
  app.add_option("scene", scene,
                 "3DGS scene (.ply, compressed .ply, .spz, .sog or meta.json, .splat); with --edit, overrides the edit "
                 "file's scene")
      ->check(CLI::ExistingFile);
  auto* edit_opt = app.add_option("--edit", edit_path,
                                  "apply a nested-cage edit file (\"splatdeform_edit\": 1; see "
                                  "docs/tools/edit-files.md) instead of --cage/--target")
                       ->check(CLI::ExistingFile);
  auto* cage_opt = app.add_option("--cage", cage_path, "rest cage (OBJ/PLY/OFF; closed, manifold, outward triangles)")
                       ->check(CLI::ExistingFile);
  auto* target_opt =
      app.add_option("--target", target_path, "the edited cage: same vertices (count and order) and faces")
          ->check(CLI::ExistingFile);
  auto* out_opt = app.add_option("-o,--out", out_path,
                                 "deformed scene: .ply keeps the input's format, SH degree and extra properties; "
                                 ".compressed.ply, .spz and .splat are lossy (the loss is printed and reported)");
  app.add_option("--coords", coords,
                 "mvc (mean value coordinates: affine edits exact) or green (Green coordinates: similarities exact, "
                 "shape-preserving; inside the cage only)")
      ->check(CLI::IsMember({"mvc", "green"}));
  app.add_option("--outside", outside,
                 "Gaussians outside the rest cage: keep (unchanged), deform (extrapolate) or drop")
      ->check(CLI::IsMember({"keep", "deform", "drop"}));
  app.add_option("--jacobian", jacobian,
                 "exact (from the coordinates' gradients, stored in the binding: analytic for MVC, differenced at bind "
                 "time for Green) or sampled (central differences along each Gaussian's axes, nothing stored)")
      ->check(CLI::IsMember({"exact", "sampled"}));
  app.add_option("--axis-step", axis_step, "sampled Jacobian: offset in standard deviations")
      ->check(tools::positive_number());
  app.add_option("--bind-cache", bind_cache,
                 "binding cache file: read if it exists (made for this scene and cage), else written");
  app.add_option("--memory-limit", memory_gib, "GiB the binding may hold at once; larger scenes are bound in chunks")
      ->check(tools::positive_number());
  std::string binding = "grid", tolerance;
  int grid_cells = GridBindingOptions{}.cells;
  CLI::Option* binding_option =
      app.add_option("--binding", binding,
                     "grid (the default: cubic B-spline interpolation of a sparse grid of exactly bound nodes where "
                     "the map is smooth within --tolerance, exact per Gaussian near the cage, all exact for a small "
                     "scene; a tenth of the memory) or exact (every Gaussian's coordinates and gradients); see "
                     "docs/tools/splatdeform.md")
          ->check(CLI::IsMember({"exact", "grid"}));
  app.add_option("--grid-cells", grid_cells,
                 "--binding grid: cells along the longest side of the scene's box (default 192)")
      ->check(CLI::Range(4, 1024));
  app.add_option("--tolerance", tolerance,
                 "--binding grid: POSITION[,JACOBIAN] errors allowed in an interpolated cell (of the cage diagonal; "
                 "relative, Frobenius), default 1e-5,1e-4")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            try {
              const std::vector<double> t = parse_numbers(text, "--tolerance");
              if (!t.empty() && t.size() <= 2 && t[0] > 0 && (t.size() == 1 || t[1] > 0)) return {};
            } catch (const std::exception&) {
            }
            return "expected POSITION[,JACOBIAN], positive numbers, not " + text;
          },
          "P[,J]"));
  auto* auto_opt = app.add_option("--auto-cage", auto_cage, "build an N-vertex cage for the scene instead of deforming")
                       ->check(CLI::Range(8, 100000));
  app.add_option("--export-cage", export_cage, "with --auto-cage: write the cage here (OBJ for Blender)");
  tools::add_splat_proxy_options(app, spo, "--auto-cage");
  auto* cam_opt = app.add_option("--cameras", cameras_path,
                                 "render before/after from these views (cameras.json or transforms*.json)")
                      ->check(CLI::ExistingFile);
  auto* orbit_opt =
      app.add_option("--orbit", orbit, "render before/after from N orbit views")->check(CLI::Range(1, 1000));
  cam_opt->excludes(orbit_opt);
  app.add_option("--render-dir", render_dir,
                 "write before/, after/ and side-by-side sheet_*.png here (default views: --orbit 4)");
  tools::add_view_options(app, view);
  app.add_option("--background", background, "render background r,g,b in [0,1], or white/black");
  tools::add_threads_option(app, threads);
  tools::AntialiasFlags aa;
  tools::add_antialias_options(app, aa);
  bool cage_overlay = false;
  app.add_flag("--cage-overlay", cage_overlay,
               "draw the cage's wireframe over the before/after renders (the rest cage before, the target after; with "
               "--edit each inner cage)");
  app.add_option("--report", report_path, "write a JSON report here");
  LatticeJob lj;
  auto* lattice_opt = app.add_option(
      "--lattice", lj.spec,
      "NX,NY,NZ: deform through a regular control lattice over the scene's robust bounds instead of a cage "
      "(with --export-lattice or --lattice-target)");
  app.add_option("--lattice-box", lj.box,
                 "the lattice's box x0,y0,z0,x1,y1,z1 (default: the robust bounds of the means, 5 % margin)");
  app.add_option("--lattice-basis", lj.basis,
                 "trilinear (local: each point follows its cell's 8 nodes) or bernstein (free-form "
                 "deformation: smooth, every node moves every point)")
      ->check(CLI::IsMember({"trilinear", "bernstein"}));
  app.add_option("--export-lattice", lj.export_path,
                 "write the lattice's rest nodes as an OBJ (vertices and lines) to edit, and stop");
  app.add_option("--lattice-target", lj.target_path,
                 "the moved lattice nodes (an OBJ with the exported nodes, in order)")
      ->check(CLI::ExistingFile);
  std::string html_path;
  app.add_option(
      "--html", html_path,
      "write an offline before/after page here: the renders under a slider, the report's figures and a 3D view of "
      "both scenes with the cage (needs --render-dir)");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  auto* frames_opt = app.add_option("--frames", frames,
                                    "with --edit: render an animation of N frames from rest to the full edit into "
                                    "DIR/frames/ (overrides the file's \"frames\")")
                         ->check(CLI::Range(0, 100000));
  auto* range_opt =
      app.add_option("--frame-range", frame_range,
                     "with --edit: render only frames A to B-1 (no scene written, no stills): shards an animation");
  frames_opt->needs(edit_opt), range_opt->needs(edit_opt);
  auto_opt->excludes(cage_opt)->excludes(target_opt)->excludes(out_opt);
  edit_opt->excludes(cage_opt)->excludes(target_opt)->excludes(auto_opt)->excludes(cam_opt)->excludes(orbit_opt);

  return tools::run_tool("splatdeform", argc, argv, app, [&]() -> int {
    const tools::ThreadLimit limit(threads);
    if (cage_overlay && render_dir.empty())
      throw InvalidInput("--cage-overlay draws on the before/after renders: give --render-dir DIR");
    if (!html_path.empty() && render_dir.empty())
      throw InvalidInput("--html shows the before/after renders: give --render-dir DIR");
    if (!html_path.empty() && lower_extension(html_path) != ".html")
      throw InvalidInput("--html " + html_path + ": expected an .html file");
    if (lattice_opt->count() > 0) {
      if (!edit_path.empty() || !cage_path.empty() || !target_path.empty() || auto_cage > 0)
        throw InvalidInput("--lattice replaces --cage/--target, --auto-cage and --edit");
      if (scene.empty()) throw InvalidInput("--lattice needs the scene");
      if (cage_overlay)
        throw InvalidInput(
            "--cage-overlay draws a cage's triangles; a lattice has none (Blender shows the exported nodes and lines)");
      lj.scene = scene, lj.out_path = out_path, lj.render_dir = render_dir, lj.report_path = report_path,
      lj.html_path = html_path;
      lj.background = background, lj.cameras_path = cameras_path, lj.orbit = orbit, lj.threads = threads,
      lj.view = view, lj.aa = aa;
      lj.quiet = quiet;
      return lattice_deform(lj);
    }
    if (!edit_path.empty())
      return edit_splats(edit_path, scene, out_path, render_dir, report_path, frames, frame_range, threads, aa,
                         cage_overlay, html_path, quiet);
    if (scene.empty()) throw InvalidInput("give the scene (.ply, .spz, .sog, .splat), or --edit FILE");
    CageJob job{scene,     cage_path,    target_path, out_path,   export_cage,         outside,     jacobian,
                coords,    cameras_path, render_dir,  background, bind_cache,          report_path, html_path,
                auto_cage, orbit,        threads,     axis_step,  memory_gib,          view,        aa,
                spo,       cage_overlay, quiet,       binding,    GridBindingOptions{}};
    job.grid.cells = grid_cells;
    if (!tolerance.empty()) {
      const std::vector<double> t = parse_numbers(tolerance, "--tolerance " + tolerance);  // checked by CLI11
      job.grid.position_tolerance = t[0];
      job.grid.jacobian_tolerance = t.size() == 2 ? t[1] : 10 * t[0];
    }
    if (binding == "grid" && jacobian != "exact") {
      // The sampled Jacobian stores nothing: the grid is the default binding only with the exact one.
      if (binding_option->count() > 0)
        throw InvalidInput("--binding grid stores the map's Jacobian: it needs --jacobian exact");
      binding = "exact";
    }
    job.binding = binding;
    return auto_cage > 0 ? job.build_cage() : job.deform();
  });
}
