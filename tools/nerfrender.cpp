// nerfrender: render a trained radiance field from a transforms file's views or an orbit.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/radiance/nerf.h>

#include <cstdio>

#include "support/cli.h"
#include "support/memory_check.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{"Render a trained radiance field: DIR/<basename of file_path>.png per view."};
  std::string model_path, cameras, out, background = "white";
  int orbit = 0, size = 0, threads = 0;
  tools::ViewOptions view;
  view.width = view.height = 256;
  view.fov = 40;
  bool quiet = false;
  app.add_option("model", model_path, "checkpoint from nerftrain (.ngp)")->required()->check(CLI::ExistingFile);
  auto* cam_opt =
      app.add_option("--cameras", cameras, "transforms_test.json (or cameras.json)")->check(CLI::ExistingFile);
  auto* orbit_opt =
      app.add_option("--orbit", orbit, "render N orbit views around the scene box")->check(CLI::Range(1, 10000));
  cam_opt->excludes(orbit_opt);
  tools::add_view_options(app, view);
  app.add_option("--size", size, "orbit image width and height (sets both)")->check(CLI::Range(1, 65536));
  tools::add_threads_option(app, threads);
  app.add_option("--background", background, "white, black or r,g,b");
  std::string format = "png";
  app.add_option("--format", format,
                 "png (8-bit RGB) or mask (8-bit PNG, 255 where alpha >= 1/2: to paint over for cagefit --masks)")
      ->check(CLI::IsMember({"png", "mask"}));
  app.add_option("--out", out, "output folder")->required();
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("nerfrender", argc, argv, app, [&]() -> int {
    if (cameras.empty() && orbit == 0) throw InvalidInput("give --cameras FILE or --orbit N");
    const tools::ThreadLimit limit(threads);
    if (size > 0) view.width = view.height = size;
    const NerfModel m = tools::doing("loading " + model_path, [&] { return NerfModel::load(model_path); });
    const std::array<float, 3> bg = tools::parse_rgb(background);
    std::vector<Camera> cams;
    if (!cameras.empty()) {
      cams = read_camera_file(cameras);
    } else {
      // An orbit around the scene box: its corners stand in for the scene.
      Eigen::Matrix<float, 8, 3, Eigen::RowMajor> corners;
      for (int k = 0; k < 8; ++k)
        for (int a = 0; a < 3; ++a)
          corners(k, a) =
              (k >> a) & 1 ? m.box_hi()[static_cast<std::size_t>(a)] : m.box_lo()[static_cast<std::size_t>(a)];
      OrbitOptions oo = tools::orbit_options(view, orbit);
      oo.percentile = 0;
      cams = orbit_cameras(corners, oo);
    }
    tools::check_image_memory(cams, cameras.empty() ? std::string("--size") : cameras);
    const std::vector<std::string> names = tools::unique_frame_names(cams);
    tools::PathPlan paths;
    paths.read("model", model_path);
    paths.read("--cameras", cameras);
    for (const std::string& n : names) paths.write("view", fs::path(out) / (n + ".png"));
    paths.check();
    fs::create_directories(out);
    tools::Progress bar("render", cams.size(), quiet, "views");
    for (std::size_t k = 0; k < cams.size(); ++k) {
      const tools::Activity doing("rendering " + names[k] + " (" + std::to_string(cams[k].width) + "x" +
                                  std::to_string(cams[k].height) + ")");
      const NerfModel::Render r = m.render(cams[k], bg);
      if (format == "mask") {
        Image mask(cams[k].width, cams[k].height, 1);
        for (std::size_t p = 0; p < r.alpha.size(); ++p) mask.data[p] = r.alpha[p] >= 0.5f ? 1.0f : 0.0f;
        write_image(fs::path(out) / (names[k] + ".png"), mask);
      } else {
        write_image(fs::path(out) / (names[k] + ".png"), r.rgb);
      }
      bar.update(k + 1);
    }
    bar.finish();
    if (!quiet) std::fprintf(stderr, "nerfrender: %zu views in %s\n", cams.size(), out.c_str());
    return 0;
  });
}
