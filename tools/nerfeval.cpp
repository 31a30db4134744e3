// nerfeval: PSNR and SSIM of rendered views against a transforms file's images (radiance-field or
// splat renders alike).
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/splat/camera.h>

#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"

namespace fs = std::filesystem;
using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{
      "PSNR and SSIM ([metrics]) of DIR/<basename of file_path>.png against the ground truth of a transforms file."};
  std::string pred, gt, background = "white", report_path;
  app.add_option("--pred", pred, "folder of rendered views")->required()->check(CLI::ExistingDirectory);
  app.add_option("--gt", gt, "transforms_test.json")->required()->check(CLI::ExistingFile);
  app.add_option("--background", background,
                 "background the RGBA ground truth is composited on: white, black or r,g,b");
  app.add_option("--report", report_path, "write a JSON report here");
  return tools::run_tool("nerfeval", argc, argv, app, [&]() -> int {
    const std::array<float, 3> bg = tools::parse_rgb(background);
    nlohmann::json frames = nlohmann::json::array();
    double sp = 0, ss = 0;
    const std::vector<NerfFrame> fr = read_nerf_transforms(gt).frames;
    if (fr.empty()) throw InvalidInput(gt + ": no frames to evaluate");
    {
      tools::PathPlan paths;
      paths.read("--gt", gt);
      for (const NerfFrame& f : fr) {
        paths.read("ground-truth image", f.image);
        paths.read("rendered view", fs::path(pred) / (tools::camera_frame_name(f.camera) + ".png"));
      }
      paths.write("--report", report_path);
      paths.check();
    }
    for (const NerfFrame& f : fr) {
      const fs::path p = fs::path(pred) / (tools::camera_frame_name(f.camera) + ".png");
      if (!fs::exists(p)) throw InvalidInput(p.string() + ": rendered view missing (for " + f.image.string() + ")");
      const Image a = read_image(p), g = read_image(f.image);
      const Image ref = composite_over(g, bg);
      double p1 = 0, s1 = 0;
      try {
        p1 = psnr(a, ref), s1 = ssim(a, ref);
      } catch (const InvalidInput& e) {
        throw InvalidInput(p.string() + " against " + f.image.string() + ": " + e.what());
      }
      sp += p1, ss += s1;
      frames.push_back({{"view", p.filename().string()}, {"psnr", p1}, {"ssim", s1}});
    }
    const double n = static_cast<double>(fr.size());
    std::printf("%zu views, background %s: PSNR %.3f dB, SSIM %.4f\n", fr.size(), background.c_str(), sp / n, ss / n);
    if (!report_path.empty())
      tools::write_report(report_path, {{"gt", gt},
                                        {"pred", pred},
                                        {"background", bg},
                                        {"views", fr.size()},
                                        {"psnr", sp / n},
                                        {"ssim", ss / n},
                                        {"frames", frames}});
    return 0;
  });
}
