// nerfedit: edit files on trained fields, and the same edit on splats and on a field agreeing.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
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

TEST_CASE(
    "nerfedit: an edit file on a trained field gives before/after renders and a report; an identity edit changes "
    "nothing",
    "[tools][radiance][edit]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r =
      run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 12 --val 1 --test 1 --size 24 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "m.ngp").string() +
              " --steps 60 --batch-rays 256 --levels 4 --log2-table 12 --march-steps 64 --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto box = nlohmann::json::parse(test::read_bytes(fs::path(data) / "transforms_train.json"))["sd_box"];
  Eigen::Vector3d lo, hi;
  for (int k = 0; k < 3; ++k) lo(k) = box[0][k].get<double>(), hi(k) = box[1][k].get<double>();
  const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  // The inner box: the middle half of the scene box, moved by 0.6 of its half-width; the outer one: the box and more.
  auto edit = [&](const nlohmann::json& ops) {
    return nlohmann::json{{"splatdeform_edit", 1},
                          {"scene", "m.ngp"},
                          {"edits",
                           {{{"inner", {{"box", {vec(c - 0.5 * h), vec(c + 0.5 * h)}}}},
                             {"outer", {{"box", {vec(c - 1.5 * h), vec(c + 1.5 * h)}}}},
                             {"target", {{"ops", ops}}},
                             {"mode", "discrete"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "move.json",
                    edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d(0.6 * h.x(), 0, 0))}}}).dump());
  write_file_atomic(d / "same.json", edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d::Zero())}}}).dump());
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "out").string() + " --report " +
              (d / "r.json").string() + " --html " + (d / "page.html").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  {  // the before/after page: both views under sliders, the figures, no 3D view (a field)
    const std::string page = test::read_bytes(d / "page.html");
    std::size_t sliders = 0;
    for (std::size_t at = page.find("class=\"sd-compare\""); at != std::string::npos;
         at = page.find("class=\"sd-compare\"", at + 1))
      ++sliders;
    CHECK(sliders == 2);
    CHECK(page.find("<td>occupancy.edited_occupied</td>") != std::string::npos);
    CHECK(page.find("No 3D view: the interactive view shows splat scenes") != std::string::npos);
    CHECK(page.find("id=\"sd-scene-before\"") == std::string::npos);
  }
  CHECK(rep["warp"] == "grid");
  const auto& w = rep["edits"][0]["warp"];
  CHECK(w["samples_moved"].get<double>() > 0);
  CHECK(w["samples_vacated"].get<double>() > 0);
  CHECK(w["samples_from_grid"].get<double>() > 0.5 * w["samples_in_reach"].get<double>());
  CHECK(w["non_converged"] == 0);
  CHECK(w["grid"]["cells_interpolated"].get<double>() > 0);
  REQUIRE(rep["views"].size() == 2);
  for (const auto& v : rep["views"]) {
    CHECK(fs::exists(v["sheet"].get<std::string>()));
    CHECK(v["mean_abs_change"].get<double>() > 1e-4);  // the part moved
  }
  // The exact warp (Newton per sample) renders the same edit alike.
  r = run("nerfedit " + (d / "move.json").string() + " --warp exact -o " + (d / "exact").string() + " --report " +
              (d / "x.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const auto xrep = nlohmann::json::parse(test::read_bytes(d / "x.json"));
  CHECK(xrep["edits"][0]["warp"]["samples_exact"] == xrep["edits"][0]["warp"]["samples_in_reach"]);
  for (std::size_t v = 0; v < 2; ++v) {
    const double a = rep["views"][v]["mean_abs_change"].get<double>(),
                 b = xrep["views"][v]["mean_abs_change"].get<double>();
    CHECK(std::abs(a - b) <= 0.02 * b);
  }
  r = run("nerfedit " + (d / "same.json").string() + " -o " + (d / "same").string() + " --report " +
              (d / "s.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  for (const auto& v : nlohmann::json::parse(test::read_bytes(d / "s.json"))["views"]) {
    CHECK(v["mean_abs_change"].get<double>() == 0.0);
    CHECK(test::read_bytes(v["before"].get<std::string>()) == test::read_bytes(v["after"].get<std::string>()));
  }
  // An animation: frame 0 is the rest field, the last the full edit (both to the bit); shards
  // (--frame-range, and the Slurm job-array script run as two tasks) render the same frames.
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "anim").string() + " --frames 3 --quiet", d.path());
  REQUIRE(r.code == 0);
  for (const auto& v : rep["views"]) {
    const std::string name = v["name"].get<std::string>();
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0000.png")) ==
          test::read_bytes(v["before"].get<std::string>()));
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0002.png")) ==
          test::read_bytes(v["after"].get<std::string>()));
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0001.png")) !=
          test::read_bytes(v["after"].get<std::string>()));
  }
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "shard").string() +
              " --frames 3 --frame-range 1:2 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  CHECK(!fs::exists(d / "shard" / "before"));  // a shard renders only its frames
  CHECK(!fs::exists(d / "shard" / "frames" / "orbit_000_0000.png"));
  CHECK(test::read_bytes(d / "shard" / "frames" / "orbit_000_0001.png") ==
        test::read_bytes(d / "anim" / "frames" / "orbit_000_0001.png"));
  for (int task = 0; task < 2; ++task) {
    const std::string cmd = "cd " + d.path().string() + " && SLURM_ARRAY_TASK_ID=" + std::to_string(task) +
                            " SLURM_ARRAY_TASK_COUNT=2 EDIT=move.json FRAMES=3 OUT=slurm BIN=" + SD_TOOLS_DIR +
                            " bash " + SD_SOURCE_DIR + "/scripts/slurm_frames.sh > slurm.log 2>&1";
    INFO(cmd << "\n" << test::read_bytes(d / "slurm.log"));
    REQUIRE(std::system(cmd.c_str()) == 0);
  }
  for (int k = 0; k < 3; ++k)
    for (const char* view : {"orbit_000", "orbit_001"}) {
      const std::string f = std::string(view) + "_000" + std::to_string(k) + ".png";
      CHECK(test::read_bytes(d / "slurm" / "frames" / f) == test::read_bytes(d / "anim" / "frames" / f));
    }
  CHECK(fs::exists(d / "slurm" / "report_0.json"));
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "o4").string() + " --frames 3 --frame-range 2:5",
          d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("--frame-range 2:5: the animation has 3 frames"));
  // A splat scene is not a field; an output over the edit file is refused; nothing written.
  nlohmann::json splat = edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d::Zero())}}});
  splat["scene"] = "limb.ply";
  write_file_atomic(d / "splat.json", splat.dump());
  r = run("nerfedit " + (d / "splat.json").string() + " -o " + (d / "o2").string(), d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("limb.ply is not a radiance-field checkpoint"));
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "o3").string() + " --report " +
              (d / "move.json").string(),
          d.path());
  CHECK(r.code == 1);
  CHECK(!fs::exists(d / "o2"));
  CHECK(!fs::exists(d / "o3"));
}

TEST_CASE(
    "nested-cage edits: one edit file on the bundled splat scene and on a field trained on its renders agrees from "
    "held-out views",
    "[tools][edit][slow]") {
  // Issue 13's consistency claim: PSNR(edited field, edited splats) ≥ PSNR(unedited field,
  // unedited splats) − 1.5 dB. The edits: the tail lift of scenes/edits, and the head and neck
  // turned 30° about the vertical inside the head tilt's cages (the 30° tilt itself shows the head
  // from below the data's −10° views and loses 2.2 dB: see the README).
  test::TempDir d;
  const std::string src = SD_SOURCE_DIR;
  Run r = run("makescene " + src + "/scenes/creature.json -o " + (d / "creature.ply").string() + " --quiet", d.path());
  REQUIRE(r.code == 0);
  r = run("nerfdata --recipe " + src + "/scenes/creature_nerf.json " + (d / "creature.ply").string() + " -o " +
              (d / "data").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  r = run("nerftrain " + (d / "data" / "transforms_train.json").string() + " -o " + (d / "f.ngp").string() +
              " --steps 1500 --box=-2,-0.5,-1.2,2,3.2,1.2 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  nlohmann::json e =
      nlohmann::json::parse(test::read_bytes(fs::path(src) / "scenes" / "edits" / "creature_head_tilt.json"));
  e["scene"] = "f.ngp";
  e["edits"][0]["target"]["ops"][0]["axis"] = {0, 1, 0};
  write_file_atomic(d / "turn.json", e.dump());
  // And the issue's own example, the continuous tail lift with its inner cage built around the tail.
  nlohmann::json tail =
      nlohmann::json::parse(test::read_bytes(fs::path(src) / "scenes" / "edits" / "creature_tail_lift.json"));
  tail["scene"] = "f.ngp";
  write_file_atomic(d / "tail.json", tail.dump());
  r = run("editbench " + (d / "turn.json").string() + " " + (d / "tail.json").string() + " --splats " +
              (d / "creature.ply").string() + " --cameras " + (d / "data" / "transforms_test.json").string() +
              " --consistency-only --report " + (d / "r.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"))["edits"];
  REQUIRE(rep.size() == 2);
  for (const auto& entry : rep) {
    const auto& c = entry["consistency"];
    INFO(entry.dump());
    CHECK(c["views"] == 10);
    CHECK(c["unedited_db"].get<double>() > 30);  // the field learned the scene (33.9 dB measured)
    CHECK(c["drop_db"].get<double>() <= 1.5);    // 1.30 dB (head turn) and 0.37 dB (tail lift) measured
    CHECK(c["drop_db"].get<double>() > 0.05);    // the edit is there to see (a rigid turn of everything: 0.12)
  }
}
