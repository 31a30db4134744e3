// Every tool's one-line errors: bad input, out of memory, bad recipe values.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "fixtures.h"
#include "support/memory_check.h"
#include "tool_test.h"

using namespace sd;
namespace fs = std::filesystem;
using test::Run;
using test::run;

TEST_CASE("tools fail with a one-line error naming the problem", "[tools][errors]") {
  test::TempDir d;
  // Argument errors: one line with the tool's name and exit code 2, like every other error.
  for (const std::string& args : {std::string("cagebuild"), std::string("cagebuild x.obj --vertices 2 -o c.obj"),
                                  std::string("splatrender --nonsense"), std::string("meshdist a.obj")}) {
    INFO(args);
    const Run a = run(args, d.path());
    INFO(a.err);
    CHECK(a.code == 2);
    CHECK(a.err.rfind(args.substr(0, args.find(' ')) + ": error: ", 0) == 0);
    CHECK(std::count(a.err.begin(), a.err.end(), '\n') == 1);
  }
  // Numbers out of range say so briefly (no 309-digit maximum); NaN and infinities, which
  // CLI11's range checks let through, are refused for every floating-point option.
  test::write_text(d / "t.json", "{}");
  const std::string t = (d / "t.json").string(), o = (d / "o").string();
  for (const auto& [args, says] : std::vector<std::pair<std::string, std::string>>{
           {"nerftrain " + t + " -o " + o + ".ngp --lr -1", "--lr: must be a positive number, not -1"},
           {"cagebuild " + t + " -o " + o + ".obj --splat-k nan", "--splat-k: must be a finite number, not nan"},
           {"splatdeform " + t + " --auto-cage 20 -o " + o + ".ply --axis-step inf",
            "--axis-step: must be a positive number, not inf"},
           {"nerfdata " + t + " -o " + o + " --margin nan", "--margin: must be a finite number, not nan"}}) {
    INFO(args);
    const Run a = run(args, d.path());
    INFO(a.err);
    CHECK(a.code == 2);
    CHECK(a.err.find(says) != std::string::npos);
    CHECK(a.err.size() < 200);
  }
  test::write_text(d / "bad.ply", "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nend_header\n");
  Run r = run("splatrender " + (d / "bad.ply").string() + " --orbit 2 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("bad.ply") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "o/orbit_000.png"));
  r = run("splatrender " + (d / "missing.ply").string() + " --orbit 2 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  // Region specs: a negative index, a file that is not there, JSON of the wrong type — each named.
  const Mesh ball = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                  Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.25);
  write_mesh(d / "ball.obj", ball);
  test::write_text(d / "wrong.json", R"({"vertices": "x"})");
  const std::vector<std::pair<std::string, std::string>> regions = {
      {"indices:-1", "region 'indices:-1': '-1' is not a vertex index"},
      {"indices:" + (d / "absent.txt").string(), "absent.txt is neither a list of vertex indices nor a file"},
      {"indices:" + (d / "wrong.json").string(), "wrong.json: the vertex indices must be a list"}};
  for (const auto& [spec, message] : regions) {
    r = run("cageedit " + (d / "ball.obj").string() + " --op translate --by 1,0,0 --region " + spec + " -o " +
                (d / "e.obj").string(),
            d.path());
    INFO(spec << ": " << r.err);
    CHECK(r.code == 1);
    CHECK(r.err.find(message) != std::string::npos);
    CHECK(r.err.find("json.exception") == std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
  CHECK_FALSE(fs::exists(d / "e.obj"));
  // An image too large for this machine's memory: refused before anything is rendered or written.
  test::RandomSceneOptions small;
  small.count = 20;
  write_gaussians(d / "small.ply", test::random_scene(small));
  r = run("splatrender " + (d / "small.ply").string() + " --orbit 1 --width 65536 --height 65536 --out " +
              (d / "huge").string(),
          d.path());
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("a 65536x65536 image needs about 256.0 GiB, more than the") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "huge"));
  r = run("splatrender " + (d / "bad.ply").string() + " --out " + (d / "o").string(), d.path());
  CHECK(r.code != 0);  // neither --cameras nor --orbit
  // Invalid values: splatrender names its flag that skips them; splatdeform, which has none, does not.
  test::write_text(d / "nan.ply",
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                   "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\n"
                   "property float scale_0\nproperty float scale_1\nproperty float scale_2\nproperty float rot_0\n"
                   "property float rot_1\nproperty float rot_2\nproperty float rot_3\nend_header\n"
                   "nan 0 1 0 0 0 0 -3 -3 -3 1 0 0 0\n");
  r = run("splatrender " + (d / "nan.ply").string() + " --orbit 1 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("1 Gaussians have NaN/Inf values (first: vertex 0); use --drop-invalid to skip them") !=
        std::string::npos);
  r = run("splatdeform " + (d / "nan.ply").string() + " --auto-cage 20 --export-cage " + (d / "c.obj").string(),
          d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("NaN/Inf values") != std::string::npos);
  CHECK(r.err.find("--drop-invalid") == std::string::npos);
  r = run("splatrender --help", d.path());
  CHECK(r.code == 0);
  r = run("makescene " + (d / "bad.ply").string() + " -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("invalid JSON") != std::string::npos);
  CHECK_FALSE(fs::exists(d / "x.ply"));
}

TEST_CASE("running out of memory and bad recipe values are one line saying what and where", "[tools][errors]") {
  test::TempDir d;
  test::RandomSceneOptions so;
  so.count = 200;
  write_gaussians(d / "s.ply", test::random_scene(so));
#if !defined(__SANITIZE_ADDRESS__)
  // Under an address-space limit of 1.5 GB the 12000² frame (about 9 GiB by the check's 64 bytes
  // per pixel) is refused before any rendering: the memory available counts the limit, and the
  // message gives both amounts. (Not under AddressSanitizer, which needs the address space for its
  // shadow memory.)
  const std::string cmd = "ulimit -v 1500000; " + std::string(SD_TOOLS_DIR) + "/splatrender " + (d / "s.ply").string() +
                          " --orbit 1 --width 12000 --height 12000 --out " + (d / "r").string() + " --quiet 2> " +
                          (d / "err.txt").string();
  const int status = std::system(cmd.c_str());
  const std::string err = test::read_bytes(d / "err.txt");
  INFO(err);
  CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 1));
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
  CHECK(err.find("splatrender: error: --width/--height: camera 0: a 12000x12000 image needs about 8.6 GiB, more "
                 "than the ") != std::string::npos);
  CHECK(err.find(" GiB of memory available") != std::string::npos);
  CHECK_FALSE(fs::exists(d / "r"));
  // An allocation that no check foresaw still ends in one line: 50M Gaussians (about 3 GB) from
  // makescene under the same limit.
  const std::string big = "ulimit -v 1500000; " + std::string(SD_TOOLS_DIR) + "/makescene " + SD_SOURCE_DIR +
                          "/scenes/creature.json --gaussians 50000000 -o " + (d / "big.ply").string() + " --quiet 2> " +
                          (d / "err2.txt").string();
  const int big_status = std::system(big.c_str());
  const std::string err2 = test::read_bytes(d / "err2.txt");
  INFO(err2);
  CHECK((WIFEXITED(big_status) && WEXITSTATUS(big_status) == 1));
  CHECK(std::count(err2.begin(), err2.end(), '\n') == 1);
  CHECK(err2.rfind("makescene: error: out of memory", 0) == 0);
  CHECK_FALSE(fs::exists(d / "big.ply"));
#endif
  // A recipe value of the wrong type: the message names the recipe and the value's JSON path.
  std::string recipe = test::read_bytes(fs::path(SD_SOURCE_DIR) / "scenes/creature.json");
  const std::string radius = "\"ra\": 0.16";
  REQUIRE(recipe.find(radius) != std::string::npos);
  recipe.replace(recipe.find(radius), radius.size(), "\"ra\": \"wide\"");
  test::write_text(d / "recipe.json", recipe);
  const Run r =
      run("makescene " + (d / "recipe.json").string() + " --gaussians 500 -o " + (d / "m.ply").string() + " --quiet",
          d.path());
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.find("recipe.json: (/primitives/1/ra) type must be number, but is string") != std::string::npos);
  CHECK(r.err.find("json.exception") == std::string::npos);
  CHECK_FALSE(fs::exists(d / "m.ply"));
  // A damaged PNG: libpng's own lines do not reach stderr; the one line names the file.
  Image img(16, 16, 3, 0.5f);
  write_image(d / "a.png", img);
  const std::string png = test::read_bytes(d / "a.png");
  test::write_text(d / "cut.png", png.substr(0, png.size() / 2));
  const Run p =
      run("splatsheet " + (d / "cut.png").string() + " " + (d / "a.png").string() + " -o " + (d / "sheet.png").string(),
          d.path());
  INFO(p.err);
  CHECK(p.code == 1);
  CHECK(std::count(p.err.begin(), p.err.end(), '\n') == 1);
  CHECK(p.err.rfind("splatsheet: error: " + (d / "cut.png").string() + ": ", 0) == 0);
  CHECK(p.err.find("libpng") == std::string::npos);
  CHECK_FALSE(fs::exists(d / "sheet.png"));
}
