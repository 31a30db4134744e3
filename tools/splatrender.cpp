// splatrender: render a Gaussian scene from cameras.json views or an orbit, to PNG or EXR.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <chrono>
#include <cstdio>

#include "support/antialias.h"
#include "support/cli.h"
#include "support/memory_check.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{
      "Render a 3DGS scene (INRIA or compressed .ply, .spz, .sog, .splat) with the reference-exact CPU tile "
      "rasterizer."};
  std::string scene, cameras_path, out_dir, format = "png", background = "0,0,0", report_path;
  int orbit = 0, sh_degree = 3, threads = 0;
  tools::ViewOptions view;
  view.width = view.height = 800;
  bool quiet = false, drop_invalid = false;
  tools::AntialiasFlags aa;
  app.add_option("scene", scene, "scene file (.ply, compressed .ply, .spz, .sog or meta.json, .splat)")->required();
  auto* cam_opt = app.add_option("--cameras", cameras_path, "INRIA cameras.json or NeRF transforms*.json");
  auto* orbit_opt =
      app.add_option("--orbit", orbit, "render N orbit views around the scene instead")->check(CLI::Range(1, 100000));
  cam_opt->excludes(orbit_opt);
  tools::add_view_options(app, view);
  app.add_option("--out", out_dir, "output directory")->required();
  app.add_option("--format", format,
                 "png (8-bit RGB), exr (float R,G,B,A,Z) or mask (8-bit PNG, 255 where alpha >= 1/2: cagefit --masks)")
      ->check(CLI::IsMember({"png", "exr", "mask"}));
  app.add_option("--background", background, "background colour r,g,b in [0,1], or white/black");
  app.add_option("--sh-degree", sh_degree, "use at most this SH degree")->check(CLI::Range(0, 3));
  tools::add_antialias_options(app, aa);
  tools::add_threads_option(app, threads);
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("--drop-invalid", drop_invalid, "skip Gaussians with NaN/Inf values or zero quaternions");
  app.add_flag("-q,--quiet", quiet, "no progress output");

  return tools::run_tool("splatrender", argc, argv, app, [&]() -> int {
    if (cameras_path.empty() && orbit == 0) throw InvalidInput("give --cameras FILE or --orbit N");
    tools::PathPlan paths;
    paths.read("scene", scene);
    paths.read("--cameras", cameras_path);
    paths.write("--report", report_path);
    paths.check();
    RasterOptions ro;
    ro.background = tools::parse_rgb(background);
    ro.sh_degree = sh_degree;
    ro.threads = threads;

    const auto t_load = std::chrono::steady_clock::now();
    ReadOptions rd;
    rd.drop_invalid = drop_invalid;
    LoadedScene loaded;
    try {
      loaded = tools::doing("reading " + scene, [&] { return load_gaussians(scene, rd); });
    } catch (const InvalidValues& e) {
      throw InvalidInput(std::string(e.what()) + "; use --drop-invalid to skip them");
    }
    const Gaussians& g = loaded.gaussians;
    const ReadStats& rr = loaded.stats;
    const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_load).count();
    const tools::AntialiasChoice mip = tools::choose_antialiasing(aa, std::nullopt, g);
    ro.antialiased = mip.antialiased;

    std::vector<Camera> cams;
    if (orbit > 0) {
      OrbitOptions oo = tools::orbit_options(view, orbit);
      oo.near_plane = ro.near_plane;
      if (g.size() == 0) throw InvalidInput(scene + ": no Gaussians to frame an orbit around (give --cameras)");
      cams = orbit_cameras(g.means, oo);
    } else {
      cams = read_camera_file(cameras_path);
    }

    // One output file per camera: repeated image names get the camera index appended.
    tools::check_image_memory(cams, cameras_path.empty() ? std::string("--width/--height") : cameras_path);
    const std::vector<std::string> names = tools::unique_frame_names(cams);
    const std::string ext = format == "mask" ? "png" : format;
    for (const std::string& n : names) paths.write("frame", fs::path(out_dir) / (n + "." + ext));
    if (orbit > 0) paths.write("the orbit's cameras.json", fs::path(out_dir) / "cameras.json");
    paths.check();
    fs::create_directories(out_dir);
    nlohmann::json frames = nlohmann::json::array();
    tools::Progress progress("render", cams.size(), quiet, "frames");
    double total_ms = 0;
    Rasterizer rasterizer;  // reuses its buffers from frame to frame
    RenderResult r;
    for (std::size_t k = 0; k < cams.size(); ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const tools::Activity doing("rendering " + names[k] + " (" + std::to_string(cams[k].width) + "x" +
                                  std::to_string(cams[k].height) + ")");
      rasterizer.render(g, cams[k], ro, r);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      total_ms += ms;
      const fs::path file = fs::path(out_dir) / (names[k] + "." + ext);
      if (format == "exr") {
        write_image(file, r.rgbaz_image(), {"R", "G", "B", "A", "Z"});
      } else if (format == "mask") {
        Image m(r.width, r.height, 1);
        for (std::size_t p = 0; p < r.alpha.size(); ++p) m.data[p] = r.alpha[p] >= 0.5f ? 1.0f : 0.0f;
        write_image(file, m);
      } else {
        write_image(file, r.rgb_image());
      }
      frames.push_back({{"name", cams[k].name},
                        {"file", file.string()},
                        {"ms", ms},
                        {"visible", r.stats.visible},
                        {"blended", r.stats.blended},
                        {"covered_pixels", r.stats.covered_pixels}});
      progress.update(k + 1);
    }
    progress.finish();
    if (orbit > 0) write_cameras_json(fs::path(out_dir) / "cameras.json", cams);
    if (!quiet)
      std::fprintf(stderr, "splatrender: %zu Gaussians (SH %d), %zu frames in %s, %.1f ms/frame\n",
                   static_cast<std::size_t>(g.size()), g.sh_degree, cams.size(), out_dir.c_str(),
                   total_ms / cams.size());
    if (!report_path.empty()) {
      tools::write_report(report_path, {{"scene", scene},
                                        {"gaussians", g.size()},
                                        {"sh_degree", g.sh_degree},
                                        {"sh_degree_used", std::min(g.sh_degree, sh_degree)},
                                        {"dropped_invalid", rr.dropped_nonfinite + rr.dropped_zero_quaternion},
                                        {"antialiased", ro.antialiased},
                                        {"antialiased_decided_by", mip.source},
                                        {"load_s", load_s},
                                        {"background", ro.background},
                                        {"frames", frames},
                                        {"mean_ms", total_ms / cams.size()}});
    }
    return 0;
  });
}
