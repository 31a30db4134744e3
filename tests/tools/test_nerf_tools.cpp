// The radiance-field tools end to end: nerfdata, nerftrain, nerfrender, nerfeval.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "fixtures.h"
#include "tool_test.h"

using namespace sd;
namespace fs = std::filesystem;
using test::limb_scene;
using test::Run;
using test::run;

TEST_CASE("nerftrain on a user's dataset: off the origin, no sd_box, one file split by --holdout",
          "[tools][radiance][bounds]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r = run("nerfdata " + (d / "limb.ply").string() + " -o " + data +
                  " --train 16 --val 0 --test 0 --size 24 --place 20,-5,3,24,-1,7 --distances 5,10 --no-box --quiet",
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto tj = nlohmann::json::parse(test::read_bytes(fs::path(data) / "transforms_train.json"));
  CHECK_FALSE(tj.contains("sd_box"));
  double near = 1e9, far = 0;
  for (const auto& f : read_nerf_transforms(fs::path(data) / "transforms_train.json").frames) {
    const double dist = (f.camera.centre() - Eigen::Vector3d(22, -3, 5)).norm();
    near = std::min(near, dist), far = std::max(far, dist);
  }
  CHECK(near == Approx(5).margin(0.5));
  CHECK(far == Approx(10).margin(0.5));
  const std::string report = (d / "t.json").string();
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "m.ngp").string() +
              " --steps 5 --batch-rays 64 --levels 2 --log2-table 10 --occupancy 16 --holdout every:4 --report " +
              report + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(report));
  CHECK(rep["box"]["rule"] == "cameras");
  CHECK(rep["holdout"]["train_views"] == 12);
  CHECK(rep["holdout"]["test_views"] == 4);
  CHECK(rep["views"] == 12);
  CHECK(rep.contains("val_psnr_white"));
  CHECK(rep["box"]["share_of_rays_crossing"].get<double>() == Approx(1.0));
  CHECK(rep["phases_seconds"]["forward"].get<double>() > 0);
  // The estimated box holds the placed scene's box.
  for (int k = 0; k < 3; ++k) {
    CHECK(rep["box"]["lo"][k].get<double>() < std::vector<double>{20, -5, 3}[static_cast<std::size_t>(k)]);
    CHECK(rep["box"]["hi"][k].get<double>() > std::vector<double>{24, -1, 7}[static_cast<std::size_t>(k)]);
  }
  // --box-from data refines it from a warm-up and says so.
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "m2.ngp").string() +
              " --steps 2 --batch-rays 64 --levels 2 --log2-table 10 --occupancy 16 --box-from data --report " +
              report + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep2 = nlohmann::json::parse(test::read_bytes(report));
  CHECK(rep2["box"]["refined_from"]["rule"] == "cameras");
  CHECK(rep2["box"]["hi"][0].get<double>() - rep2["box"]["lo"][0].get<double>() <=
        rep2["box"]["refined_from"]["hi"][0].get<double>() - rep2["box"]["refined_from"]["lo"][0].get<double>());
  // Errors, one line each.
  const std::string base = "nerftrain " + data + "/transforms_train.json -o " + (d / "x.ngp").string() + " --steps 1 ";
  for (const auto& [args, message] : std::vector<std::pair<std::string, std::string>>{
           {"--box-from file", "--box-from file, but the file has neither 'sd_box' nor instant-ngp's"},
           {"--box 1,2,3", "--box must be six numbers x0,y0,z0,x1,y1,z1, not '1,2,3'"},
           {"--box 1,2,3,4,5,6,7", "--box must be six numbers"},
           {"--box 1,2,3,4,5,x", "--box must be six numbers"},
           {"--box 1,2,3,0,5,6", "--box: the upper corner must exceed the lower on every axis"},
           {"--box 0,0,0,1,1,1 --box-from cameras", "give --box or --box-from, not both"},
           {"--holdout every:1", "--holdout must be every:N with N >= 2, not 'every:1'"},
           {"--holdout 8", "--holdout must be every:N"},
           {"--holdout every:8 --val " + data + "/transforms_train.json", "give --val or --holdout, not both"}}) {
    r = run(base + args, d.path());
    INFO(args << ": " << r.err);
    CHECK(r.code != 0);
    CHECK(r.err.find(message) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK_FALSE(fs::exists(d / "x.ngp"));
  }
}

TEST_CASE("nerfdata, nerftrain, nerfrender and nerfeval run end to end", "[tools][radiance]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r =
      run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 12 --val 2 --test 3 --size 24 --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* f :
       {"transforms_train.json", "transforms_val.json", "transforms_test.json", "train/r_11.png", "test/r_2.png"})
    CHECK(fs::exists(fs::path(data) / f));
  const Image view = read_image(fs::path(data) / "train/r_0.png");
  CHECK(view.channels == 4);
  CHECK(view.width == 24);
  // The written cameras read back and see the scene box's centre inside the image.
  const auto frames = read_nerf_transforms(fs::path(data) / "transforms_test.json").frames;
  REQUIRE(frames.size() == 3);
  const auto tj = nlohmann::json::parse(test::read_bytes(fs::path(data) / "transforms_test.json"));
  Eigen::Vector3d centre;
  for (int k = 0; k < 3; ++k) centre(k) = 0.5 * (tj["sd_box"][0][k].get<double>() + tj["sd_box"][1][k].get<double>());
  for (const auto& f : frames) {
    const Eigen::Vector2d uv = f.camera.project(centre);
    CHECK(uv.x() == Approx(11.5).margin(1.0));
    CHECK(uv.y() == Approx(11.5).margin(1.0));
  }
  const std::string model = (d / "m.ngp").string();
  r = run("nerftrain " + data + "/transforms_train.json -o " + model +
              " --steps 40 --batch-rays 256 --levels 4 --log2-table 12 --march-steps 64 --val " + data +
              "/transforms_val.json --report " + (d / "train.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto tr = nlohmann::json::parse(test::read_bytes(d / "train.json"));
  CHECK(tr["steps"] == 40);
  CHECK(tr["rays_per_second"].get<double>() > 0);
  // Measured: 17.0 dB after 40 steps (deterministic for the seed and thread count).
  CHECK(tr["val_psnr_white"].get<double>() > 15);
  r = run("nerfrender " + model + " --cameras " + data + "/transforms_test.json --out " + (d / "pred").string() +
              " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* f : {"r_0.png", "r_1.png", "r_2.png"}) CHECK(fs::exists(d / "pred" / f));
  r = run("nerfeval --pred " + (d / "pred").string() + " --gt " + data + "/transforms_test.json --report " +
              (d / "eval.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto ev = nlohmann::json::parse(test::read_bytes(d / "eval.json"));
  CHECK(ev["views"] == 3);
  // Measured: 17.5 dB, SSIM 0.50. A constant prediction — the white background alone — must
  // score clearly worse: the field learned the scene, not the background.
  double flat_psnr = 0, flat_ssim = 0;
  for (const auto& f : frames) {
    const Image gt = composite_over(read_image(f.image), {1, 1, 1});
    const Image white(gt.width, gt.height, 3, 1.0f);
    flat_psnr += psnr(white, gt) / 3, flat_ssim += ssim(white, gt) / 3;
  }
  INFO("white background alone: " << flat_psnr << " dB, SSIM " << flat_ssim);
  CHECK(ev["psnr"].get<double>() > 15.5);
  CHECK(ev["psnr"].get<double>() > flat_psnr + 2);
  CHECK(ev["ssim"].get<double>() > 0.4);
  CHECK(ev["ssim"].get<double>() > flat_ssim + 0.05);
  // A fixed training background is accepted and reported.
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "w.ngp").string() +
              " --steps 5 --batch-rays 64 --levels 2 --log2-table 10 " + "--background white --occupancy 16 --report " +
              (d / "w.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "w.json"))["background"] == "white");
  // nerfeval scores splat renders too: splatrender from the test transforms, over white, gives
  // back the dataset's views (made by the same rasterizer) almost exactly.
  r = run("splatrender " + (d / "limb.ply").string() + " --cameras " + data +
              "/transforms_test.json --background white --out " + (d / "splat").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  r = run("nerfeval --pred " + (d / "splat").string() + " --gt " + data + "/transforms_test.json --report " +
              (d / "se.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "se.json"))["psnr"].get<double>() > 38);
  // One-line errors: a damaged checkpoint, a missing rendered view.
  write_file_atomic(d / "bad.ngp",
                    "SDNGPFLD and then nothing useful at all, not even a full header of sixty bytes or more");
  r = run("nerfrender " + (d / "bad.ngp").string() + " --orbit 1 --out " + (d / "o").string(), d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("bad.ngp") != std::string::npos);
  r = run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --quiet", d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("not an empty folder") != std::string::npos);
  r = run("nerftrain " + data + "/transforms_train.json -o " + data + "/transforms_train.json --steps 1", d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("inputs are never overwritten") != std::string::npos);
  // A configuration far beyond any machine's memory is refused before reading the images, with
  // the size it would need, and nothing is written.
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "huge.ngp").string() +
              " --levels 32 --log2-table 24 --batch-rays 1048576 --march-steps 16384 --quiet",
          d.path());
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.find("this configuration needs about") != std::string::npos);
  CHECK(r.err.find("GiB of memory available") != std::string::npos);
  CHECK_FALSE(fs::exists(d / "huge.ngp"));
  fs::remove(d / "pred" / "r_1.png");
  r = run("nerfeval --pred " + (d / "pred").string() + " --gt " + data + "/transforms_test.json", d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("r_1.png: rendered view missing") != std::string::npos);
}
