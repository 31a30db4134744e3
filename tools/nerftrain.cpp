// nerftrain: train a hash-grid radiance field from a NeRF-synthetic transforms file.
#include <malloc.h>
#include <sd/core/error.h>
#include <sd/radiance/nerf.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "support/cli.h"
#include "support/memory_check.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/recipe.h"
#include "support/view.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {
constexpr int kRefineSteps = 200;
nlohmann::json box_report(const SceneBox& b, double share) {
  nlohmann::json j = {{"rule", b.rule},
                      {"reason", b.reason},
                      {"lo", b.lo},
                      {"hi", b.hi},
                      {"cameras", b.cameras},
                      {"cameras_inside", b.cameras_inside},
                      {"wants_outer_region", b.wants_outer}};
  if (share >= 0) j["share_of_rays_crossing"] = share;
  if (b.rule == "cameras") j["focus"] = b.focus, j["cameras_seeing_focus"] = b.cameras_seeing_focus;
  if (b.rule == "instant-ngp") j["aabb_scale"] = b.aabb_scale;
  return j;
}
}  // namespace

int main(int argc, char** argv) {
  // Training allocates batch-sized arrays of a slightly different size every step; keep them on
  // the heap instead of fresh mmaps so they are not page-faulted in again each time (~30 % of
  // the run time before this).
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  CLI::App app{"Train a hash-grid radiance field (Instant-NGP style) on the CPU from posed images."};
  std::string transforms, out, val_path, report_path, box_text, box_from = "auto", holdout, outer = "auto";
  TrainOptions o = cpu_train_options();
  int downscale = 1, threads = 0;
  std::string background = "random";
  bool quiet = false;
  app.add_option("transforms", transforms, "transforms_train.json (NeRF-synthetic layout)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", out, "model checkpoint to write (.ngp)")->required();
  tools::add_recipe_options(app, o);
  app.add_option("--seed", o.seed, "random seed (results are deterministic for a seed, whatever the thread count)");
  app.add_option("--background", background,
                 "training background for RGBA images: random (default), white, black or r,g,b");
  app.add_option("--downscale", downscale, "downscale the images by this integer factor")->check(CLI::Range(1, 64));
  app.add_option("--val", val_path, "validation transforms: PSNR on its views at the end");
  app.add_option("--holdout", holdout,
                 "hold out frames of the training file for validation: every:N (every N-th by file name, "
                 "the LLFF / mip-NeRF 360 convention; N = 8 there)");
  app.add_option("--box", box_text, "scene box x0,y0,z0,x1,y1,z1 (world units), overriding the data's");
  app.add_option("--box-from", box_from,
                 "where the scene box comes from: auto (sd_box, else instant-ngp's scale/offset/aabb_scale, "
                 "else the cameras), file, cameras, or data (auto refined by a short warm-up run)")
      ->check(CLI::IsMember({"auto", "file", "cameras", "data"}));
  app.add_option("--outer", outer,
                 "outer region beyond the box for unbounded scenes (scene contraction): auto (on when the data "
                 "asks: instant-ngp aabb_scale > 1, or cameras inside the box), on, off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  tools::add_threads_option(app, threads);
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("nerftrain", argc, argv, app, [&]() -> int {
    const tools::ThreadLimit limit(threads);
    o.threads = threads;
    if (background != "random") o.background = tools::parse_rgb(background);
    if (!box_text.empty() && app.count("--box-from")) throw InvalidInput("give --box or --box-from, not both");
    const std::array<double, 6> given =
        box_text.empty() ? std::array<double, 6>{} : tools::parse_box(box_text, "--box");
    if (!holdout.empty() && !val_path.empty()) throw InvalidInput("give --val or --holdout, not both");
    int every = 0;
    if (!holdout.empty()) {
      char* end = nullptr;
      const long n = holdout.rfind("every:", 0) == 0 ? std::strtol(holdout.c_str() + 6, &end, 10) : 0;
      if (!end || *end != '\0' || n < 2 || n > 1000000)
        throw InvalidInput("--holdout must be every:N with N >= 2, not '" + holdout + "'");
      every = static_cast<int>(n);
    }
    const NerfTransforms tr = tools::doing("reading " + transforms, [&] { return read_nerf_transforms(transforms); });
    if (tr.frames.empty()) throw InvalidInput(transforms + ": no frames");
    std::vector<NerfFrame> train_frames = tr.frames, val_frames;
    if (every) {
      FrameSplit split = holdout_split(tr.frames, every, transforms);
      train_frames = std::move(split.train), val_frames = std::move(split.test);
    } else if (!val_path.empty()) {
      val_frames = read_nerf_transforms(val_path).frames;
      if (val_frames.empty()) throw InvalidInput(val_path + ": no frames");
    }
    {
      tools::PathPlan paths;
      paths.read("transforms file", transforms);
      paths.read("--val", val_path);
      double pixels = 0;  // of the training images, after --downscale
      for (const auto* frames : {&train_frames, &val_frames})
        for (const NerfFrame& f : *frames) {
          const std::string& file = frames == &val_frames && !val_path.empty() ? val_path : transforms;
          if (!fs::exists(f.image))
            throw InvalidInput(file + ": image " + f.image.string() + " of frame '" + f.camera.name + "' not found");
          paths.read("image of " + file, f.image);
          pixels += std::ceil(double(f.camera.width) / downscale) * std::ceil(double(f.camera.height) / downscale);
        }
      paths.write("-o", out);
      paths.write("--report", report_path);
      paths.check();
      // A configuration too large for this machine is refused now, not as a bad_alloc (or the
      // swap) an hour into training.
      const TrainingMemory need = training_memory(o, pixels);
      const double available = tools::available_memory_bytes(), GiB = double(1u << 30);
      if (available > 0 && need.total() > available) {
        char msg[400];
        std::snprintf(
            msg, sizeof msg,
            "this configuration needs about %.1f GiB (model with gradients and Adam moments %.1f GiB, a batch's "
            "samples "
            "%.1f GiB, images %.1f GiB), more than the %.1f GiB of memory available: lower --log2-table, --levels, "
            "--batch-rays or --march-steps, or --downscale the images",
            need.total() / GiB, need.model / GiB, need.batch / GiB, need.images / GiB, available / GiB);
        throw InvalidInput(msg);
      }
    }
    // The scene box: by hand, or from the data (the rules of sd/radiance/bounds.h).
    const BoxSource source = parse_box_source(box_from);
    NerfTransforms train_tr = tr;
    train_tr.frames = train_frames;
    SceneBox box;
    if (box_text.empty()) {
      box = choose_scene_box(train_tr, source == BoxSource::Data ? BoxSource::Auto : source, transforms);
    } else {
      std::vector<Camera> cams;
      for (const NerfFrame& f : train_frames) cams.push_back(f.camera);
      const std::array<double, 6> v = given;
      box = given_box({float(v[0]), float(v[1]), float(v[2])}, {float(v[3]), float(v[4]), float(v[5])}, cams);
    }
    Dataset data = tools::doing("reading the images of " + transforms,
                                [&] { return read_frames(train_frames, transforms, downscale); });
    data.bounds = box, data.box_lo = box.lo, data.box_hi = box.hi;
    std::optional<Dataset> val;
    if (!val_frames.empty())
      val = tools::doing("reading the validation images",
                         [&] { return read_frames(val_frames, val_path.empty() ? transforms : val_path, downscale); });
    const SceneBox first = box;
    double warmup_seconds = 0;
    if (source == BoxSource::Data) {
      const auto tw = std::chrono::steady_clock::now();
      tools::Progress wbar("warm-up", static_cast<std::size_t>(kRefineSteps), quiet, "steps");
      box = tools::doing("refining the scene box", [&] {
        return refine_box_from_density(data, o, kRefineSteps,
                                       [&](int step) { wbar.update(static_cast<std::size_t>(step)); });
      });
      wbar.finish();
      warmup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tw).count();
      data.bounds = box, data.box_lo = box.lo, data.box_hi = box.hi;
    }
    if (outer != "auto") o.outer = outer == "on";
    const bool outer_on = o.outer.value_or(box.wants_outer);
    const double share = share_of_rays_crossing(data, box.lo, box.hi);
    if (!quiet) {
      std::fprintf(
          stderr,
          "nerftrain: scene box [%.4g, %.4g, %.4g] – [%.4g, %.4g, %.4g] from %s: %s; %.1f %% of the %s rays cross it\n",
          box.lo[0], box.lo[1], box.lo[2], box.hi[0], box.hi[1], box.hi[2], box.rule.c_str(), box.reason.c_str(),
          100 * share, data.images[0].channels == 4 ? "foreground" : "training");
      if (outer_on)
        std::fprintf(stderr, "nerftrain: with an outer region beyond the box (%s)\n",
                     outer == "on"        ? "--outer on"
                     : box.aabb_scale > 1 ? "aabb_scale > 1"
                                          : "cameras inside the box");
    }
    tools::Progress bar("train", static_cast<std::size_t>(o.steps), quiet, "steps");
    const auto t0 = std::chrono::steady_clock::now();
    double last_loss = 0, last_psnr = 0;
    std::size_t samples = 0;
    nlohmann::json curve = nlohmann::json::array();
    o.progress = [&](int step, double loss, double p, std::size_t ns) {
      last_loss = loss, last_psnr = p, samples += ns;
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      char note[128];
      std::snprintf(note, sizeof note, "loss %.4f  PSNR %.2f dB  %.0f rays/s", loss, p,
                    el > 0 ? step * double(o.batch_rays) / el : 0.0);
      bar.set_note(note);
      bar.update(static_cast<std::size_t>(step));
      if (step % 100 == 0 || step == o.steps)
        curve.push_back({{"step", step},
                         {"loss", loss},
                         {"psnr", p},
                         {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}});
    };
    TrainOptions::Stats phases;
    o.stats = &phases;
    double first100 = 0;
    const auto progress = o.progress;
    o.progress = [&](int step, double loss, double p, std::size_t ns) {
      progress(step, loss, p, ns);
      if (step == std::min(100, o.steps))
        first100 = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    const NerfModel m = tools::doing("training", [&] { return train_nerf(data, o); });
    bar.finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    m.save(out);
    nlohmann::json report = {
        {"transforms", transforms},
        {"model", out},
        {"views", data.cameras.size()},
        {"steps", o.steps},
        {"batch_rays", o.batch_rays},
        {"levels", o.field.grid.levels},
        {"log2_table", o.field.grid.log2_table},
        {"seed", o.seed},
        {"background", background},
        {"seconds", seconds},
        {"rays_per_second", o.steps * double(o.batch_rays) / std::max(seconds, 1e-9)},
        {"samples_per_second", double(samples) / std::max(seconds, 1e-9)},
        {"final_batch_loss", last_loss},
        {"final_batch_psnr", last_psnr},
        {"occupied_fraction", m.occupancy().occupied_fraction()},
        {"box", box_report(box, share)},
        {"phases_seconds",
         {{"occupancy", phases.occupancy},
          {"rays", phases.rays},
          {"forward", phases.forward},
          {"composite", phases.composite},
          {"backward", phases.backward},
          {"optimizer", phases.optimizer}}},
        {"first_100_steps_seconds", first100},
        {"outer_region", outer_on},
        {"share_of_samples_in_box", phases.samples ? double(phases.samples_in_box) / double(phases.samples) : 1.0},
        {"curve", curve}};
    if (source == BoxSource::Data)
      report["box"]["refined_from"] = box_report(first, -1), report["box"]["warmup_seconds"] = warmup_seconds;
    if (every)
      report["holdout"] = {{"every", every}, {"train_views", train_frames.size()}, {"test_views", val_frames.size()}};
    if (val) {
      double sum = 0;
      for (std::size_t k = 0; k < val->cameras.size(); ++k) {
        sum += psnr(m.render(val->cameras[k], {1, 1, 1}).rgb, composite_over(val->images[k], {1, 1, 1}));
      }
      report["val_psnr_white"] = sum / static_cast<double>(val->cameras.size());
    }
    if (!quiet) {
      std::fprintf(stderr, "nerftrain: %d steps in %.1f s (%.0f rays/s), last batch PSNR %.2f dB", o.steps, seconds,
                   report["rays_per_second"].get<double>(), last_psnr);
      if (val)
        std::fprintf(stderr, ", validation PSNR %.2f dB (white background)", report["val_psnr_white"].get<double>());
      std::fprintf(stderr, " -> %s\n", out.c_str());
    }
    if (!report_path.empty()) tools::write_report(report_path, report);
    return 0;
  });
}
