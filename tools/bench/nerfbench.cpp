// nerfbench: radiance-field figures for `make bench`: training rays/s and samples/s, PSNR on the
// held-out test views against training wall time, and rendering a 256×256 image.
#include <malloc.h>
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/radiance/nerf.h>

#include <chrono>
#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"
#include "support/recipe.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  CLI::App app{"Benchmark training and rendering the hash-grid radiance field (nerftrain's default recipe)."};
  std::vector<std::string> datasets = {"out/nerf/creature"};
  int interval = 250;
  std::string report_path, kernels = "auto";
  app.add_option("--data", datasets, "dataset folders (transforms_train.json, transforms_test.json), repeatable");
  TrainOptions recipe = cpu_train_options();  // nerftrain's defaults
  tools::add_recipe_options(app, recipe);
  app.add_option("--eval-every", interval, "evaluate the test views every N steps")->check(CLI::Range(1, 1000000));
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_option("--mlp-kernels", kernels, "MLP kernels: auto (the best this CPU runs), avx512, avx2 or baseline")
      ->check(CLI::IsMember({"auto", "avx512", "avx2", "baseline"}));
  return tools::run_tool("nerfbench", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    for (const auto& dir : datasets)
      for (const char* f : {"transforms_train.json", "transforms_test.json"})
        paths.read("dataset file", fs::path(dir) / f);
    paths.write("--report", report_path);
    paths.check();
    if (recipe.steps < 1) throw InvalidInput("--steps: a benchmark needs at least one step");
    const char* kernel_name = use_mlp_kernels(kernels == "avx512"     ? MlpKernels::Avx512
                                              : kernels == "avx2"     ? MlpKernels::Avx2
                                              : kernels == "baseline" ? MlpKernels::Baseline
                                                                      : MlpKernels::Auto);
    std::printf("MLP kernels: %s\n", kernel_name);
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& dir : datasets) {
      const fs::path train_path = fs::path(dir) / "transforms_train.json",
                     test_path = fs::path(dir) / "transforms_test.json";
      if (!fs::exists(train_path) || !fs::exists(test_path)) {
        std::printf("%s: skipped (no transforms_train/test.json; scripts/nerf_dataset.sh makes the bundled one)\n",
                    dir.c_str());
        continue;
      }
      const Dataset train = read_nerf_dataset(train_path), test = read_nerf_dataset(test_path);
      std::vector<Image> truth;
      for (const Image& g : test.images) truth.push_back(composite_over(g, {1, 1, 1}));
      TrainOptions o = recipe;
      double paused = 0, samples = 0;
      const auto t0 = Clock::now();
      nlohmann::json curve = nlohmann::json::array();
      std::printf(
          "%s: %zu training views %dx%d, %zu test views; scene box from %s [%.3g, %.3g, %.3g] - [%.3g, %.3g, %.3g]\n  "
          "%6s %9s %9s %9s\n",
          dir.c_str(), train.cameras.size(), train.cameras[0].width, train.cameras[0].height, test.cameras.size(),
          train.bounds.rule.c_str(), train.box_lo[0], train.box_lo[1], train.box_lo[2], train.box_hi[0],
          train.box_hi[1], train.box_hi[2], "step", "train s", "PSNR", "SSIM");
      o.progress = [&](int, double, double, std::size_t ns) { samples += static_cast<double>(ns); };
      o.inspect_interval = interval;
      o.inspect = [&](int step, const NerfModel& m) {
        const auto te = Clock::now();
        double p = 0, s = 0;
        for (std::size_t k = 0; k < test.cameras.size(); ++k) {
          const Image img = m.render(test.cameras[k], {1, 1, 1}).rgb;
          p += psnr(img, truth[k]), s += ssim(img, truth[k]);
        }
        p /= static_cast<double>(test.cameras.size()), s /= static_cast<double>(test.cameras.size());
        const double train_s = std::chrono::duration<double>(te - t0).count() - paused;
        paused += std::chrono::duration<double>(Clock::now() - te).count();
        std::printf("  %6d %9.1f %9.2f %9.4f\n", step, train_s, p, s);
        std::fflush(stdout);
        curve.push_back({{"step", step}, {"train_seconds", train_s}, {"psnr", p}, {"ssim", s}});
      };
      const NerfModel m = train_nerf(train, o);
      const double train_s = std::chrono::duration<double>(Clock::now() - t0).count() - paused;
      // Rendering a 256×256 view (the first test camera, intrinsics scaled).
      Camera c = test.cameras[0];
      const double k = 256.0 / c.width;
      c.width = c.height = 256, c.fx *= k, c.fy *= k, c.cx *= k, c.cy *= k;
      const auto tr = Clock::now();
      const NerfModel::Render r = m.render(c, {1, 1, 1});
      const double render_s = std::chrono::duration<double>(Clock::now() - tr).count();
      const double rays = double(o.steps) * o.batch_rays;
      std::printf(
          "  training: %.1f s, %.0f rays/s, %.0f samples/s; render 256x256: %.3f s, %.0f rays/s, %.0f samples/s\n",
          train_s, rays / train_s, samples / train_s, render_s, 65536 / render_s,
          static_cast<double>(r.samples) / render_s);
      rows.push_back({{"data", dir},
                      {"train_views", train.cameras.size()},
                      {"test_views", test.cameras.size()},
                      {"steps", o.steps},
                      {"recipe",
                       {{"batch_rays", o.batch_rays},
                        {"levels", o.field.grid.levels},
                        {"log2_table", o.field.grid.log2_table},
                        {"max_resolution", o.field.grid.max_resolution},
                        {"march_steps", o.march_steps},
                        {"lr", o.lr},
                        {"lr_final", o.lr_final},
                        {"occupancy", o.occupancy.resolution}}},
                      {"box_rule", train.bounds.rule},
                      {"box", {train.box_lo, train.box_hi}},
                      {"train_seconds", train_s},
                      {"train_rays_per_second", rays / train_s},
                      {"train_samples_per_second", samples / train_s},
                      {"render_256_seconds", render_s},
                      {"render_rays_per_second", 65536 / render_s},
                      {"render_samples_per_second", static_cast<double>(r.samples) / render_s},
                      {"curve", curve}});
    }
    if (!report_path.empty()) tools::write_report(report_path, {{"mlp_kernels", kernel_name}, {"datasets", rows}});
    return 0;
  });
}
