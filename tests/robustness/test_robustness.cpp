// The robustness campaign: every bad or adversarial command line the hostile-user trials found
// (issue "nothing lost, nothing wrong accepted"), crafted afresh and run against the real tools.
// Each case must exit with the expected code and one line "<tool>: error: …" naming the file or
// option at fault, write none of its outputs, leave every input byte for byte as it was and leave
// no temporary file behind. Kill trials check the same under SIGTERM and SIGINT.
#include <sd/core/coords/binding.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>
#include <sd/splat/scene_io.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <map>
#include <thread>

#include "campaign.h"
#include "fixtures.h"

using namespace sd;
using namespace campaign;
namespace fs = std::filesystem;

namespace {

std::string box_obj(const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& boxes) {
  std::string obj;
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  int base = 1;
  for (const auto& [lo, hi] : boxes) {
    for (int k = 0; k < 8; ++k)
      obj += "v " + std::to_string(k & 1 ? hi.x() : lo.x()) + " " + std::to_string(k & 2 ? hi.y() : lo.y()) + " " +
             std::to_string(k & 4 ? hi.z() : lo.z()) + "\n";
    for (const auto& t : f)
      obj += "f " + std::to_string(base + t[0]) + " " + std::to_string(base + t[1]) + " " +
             std::to_string(base + t[2]) + "\n";
    base += 8;
  }
  return obj;
}

}  // namespace

TEST_CASE("no command line overwrites an input or puts two outputs on one path", "[tools][paths][robustness]") {
  // Every case the hostile-user campaign found (and the symbolic-link and "./" spellings): the tool
  // refuses before any work with one line naming the path, exits 1, leaves the input byte for
  // byte as it was and writes nothing.
  test::TempDir d;
  const Mesh ball = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                  Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.25);
  write_mesh(d / "spot.obj", ball);
  write_mesh(d / "edit.obj", ball);
  test::RandomSceneOptions so;
  so.count = 50;
  write_gaussians(d / "scene.ply", test::random_scene(so));
  Image img;
  img.width = img.height = 8;
  img.channels = 3;
  img.data.assign(8 * 8 * 3, 0.5f);
  write_image(d / "a.png", img);
  write_image(d / "b.png", img);
  fs::create_directories(d / "pred");
  fs::create_directories(d / "folder.ply");
  write_image(d / "pred/r_0.png", img);
  test::write_text(
      d / "transforms.json",
      R"({"camera_angle_x": 0.7, "frames": [{"file_path": "a", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]})");
  test::write_text(
      d / "gt.json",
      R"({"camera_angle_x": 0.7, "frames": [{"file_path": "b", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]})");
  fs::copy_file(fs::path(SD_SOURCE_DIR) / "scenes/creature.json", d / "recipe.json");
  fs::create_symlink(d / "spot.obj", d / "link.obj");
  test::write_text(d / "e.json", R"({"splatdeform_edit": 1, "scene": "scene.ply", "edits": [{"inner": "spot.obj",
    "outer": {"box": [[-1.5,-1.5,-1.5],[1.5,1.5,1.5]]}, "target": {"ops": [{"op": "translate", "by": [0.1,0,0]}]}}]})");
  const std::vector<std::string> inputs = {"spot.obj",        "edit.obj", "scene.ply",   "a.png", "b.png",
                                           "transforms.json", "gt.json",  "recipe.json", "e.json"};
  std::map<std::string, std::string> before;
  for (const auto& f : inputs) before[f] = test::read_bytes(d / f);
  const std::string D = d.path().string() + "/";
  struct Case {
    std::string args, names, absent;  // the command, a path the message names, an output that must not appear
  };
  const std::vector<Case> cases = {
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "spot.obj", "spot.obj", ""},
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "./spot.obj", "spot.obj", ""},
      {"cagebuild " + D + "link.obj --vertices 20 -o " + D + "spot.obj", "spot.obj", ""},
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "c.obj --report " + D + "spot.obj", "spot.obj", "c.obj"},
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "c.obj --proxy-out " + D + "spot.obj", "spot.obj",
       "c.obj"},
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "c.obj --proxy-out " + D + "c.obj", "c.obj", "c.obj"},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D +
           "out.ply --report " + D + "scene.ply",
       "scene.ply", "out.ply"},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D +
           "out.ply --report " + D + "out.ply",
       "out.ply", "out.ply"},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D + "edit.obj",
       "edit.obj", ""},
      {"splatdeform " + D + "scene.ply --auto-cage 20 --export-cage " + D + "scene.ply", "scene.ply", ""},
      {"splatrender " + D + "scene.ply --orbit 1 --width 8 --height 8 --out " + D + "r --report " + D + "scene.ply",
       "scene.ply", "r"},
      {"meshdist " + D + "spot.obj " + D + "edit.obj --report " + D + "spot.obj", "spot.obj", ""},
      {"cageedit " + D + "spot.obj --op translate --by 1,0,0 -o " + D + "e.obj --report " + D + "spot.obj", "spot.obj",
       "e.obj"},
      {"nerftrain " + D + "transforms.json -o " + D + "m.ngp --report " + D + "transforms.json", "transforms.json",
       "m.ngp"},
      {"nerftrain " + D + "transforms.json -o " + D + "a.png", "a.png", ""},
      {"nerfeval --pred " + D + "pred --gt " + D + "gt.json --report " + D + "gt.json", "gt.json", ""},
      {"makescene " + D + "recipe.json -o " + D + "s.ply --report " + D + "recipe.json", "recipe.json", "s.ply"},
      {"makescene " + D + "recipe.json -o " + D + "s.ply --mesh " + D + "recipe.json", "recipe.json", "s.ply"},
      {"makescene " + D + "recipe.json -o " + D + "s.ply --mesh " + D + "s.ply", "s.ply", "s.ply"},
      {"splatsheet " + D + "a.png " + D + "b.png -o " + D + "a.png", "a.png", ""},
      {"splatdeform --edit " + D + "e.json -o " + D + "scene.ply", "scene.ply", ""},
      {"splatdeform --edit " + D + "e.json -o " + D + "out.ply --report " + D + "e.json", "e.json", "out.ply"},
      {"splatdeform --edit " + D + "e.json -o " + D + "out.ply --render-dir " + D + "a.png", "a.png", "out.ply"},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D +
           "out.ply --render-dir " + D + "rd --report " + D + "p.html --html " + D + "p.html",
       "p.html", "out.ply"},
      {"splatdeform " + D + "scene.ply --lattice 3,3,3 --export-lattice " + D + "scene.ply", "scene.ply", ""},
      {"splatdeform " + D + "scene.ply --lattice 3,3,3 --lattice-target " + D + "edit.obj -o " + D + "edit.obj",
       "edit.obj", ""},
      {"cagetransfer --cage " + D + "spot.obj --harmonic y --target " + D + "edit.obj -o " + D + "edit.obj", "edit.obj",
       ""},
      {"cagetransfer --cage " + D + "spot.obj --harmonic y --target " + D + "edit.obj -o " + D + "t.ply --cage-out " +
           D + "spot.obj",
       "spot.obj", "t.ply"},
      {"cagetransfer --cage " + D + "spot.obj --harmonic y --target " + D + "scene.ply -o " + D + "t.ply --values " +
           D + "t.ply",
       "t.ply", "t.ply"},
      // Outputs that could not be written are found before the work, not after it.
      {"cagebuild " + D + "spot.obj --vertices 20 -o " + D + "c.obj --report " + D + "spot.obj/r.json",
       "is not a folder", "c.obj"},
      {"cageedit " + D + "spot.obj --op translate --by 1,0,0 -o " + D + "e.obj --report " + D + "pred",
       "pred is a folder", "e.obj"},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D + "folder.ply",
       "folder.ply is a folder", ""},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D +
           "out.ply --report " + D + "a.png/x/r.json",
       "a.png is not a folder", "out.ply"},
  };
  for (const Case& c : cases) {
    INFO(c.args);
    const bool has_quiet = c.args.rfind("splatsheet", 0) != 0 && c.args.rfind("nerfeval", 0) != 0;
    const test::ToolRun r = test::run_tool(c.args + (has_quiet ? " --quiet" : ""), d.path());
    INFO(r.err);
    CHECK(r.code == 1);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(r.err.find(c.names) != std::string::npos);
    for (const auto& f : inputs) CHECK(test::read_bytes(d / f) == before[f]);
    if (!c.absent.empty()) CHECK_FALSE(fs::exists(d / c.absent));
  }
}

TEST_CASE("every bad input is refused with one line naming it, before anything is written",
          "[tools][errors][robustness]") {
  test::TempDir d;
  const std::string D = d.path().string() + "/";
  // Good inputs.
  const Mesh ball = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                  Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.3);
  write_mesh(d / "spot.obj", ball);
  Mesh moved = ball;
  moved.V.col(0).array() += 0.1;
  write_mesh(d / "edit.obj", moved);
  Rng rng(3);
  Gaussians g = test::random_gaussians(60, 1, rng);
  g.means *= 0.3f;  // inside the cage
  write_gaussians(d / "scene.ply", g);
  write_image(d / "a.png", Image(8, 8, 3, 0.5f));
  test::write_text(
      d / "transforms.json",
      R"({"camera_angle_x": 0.7, "frames": [{"file_path": "a", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]})");
  test::write_text(d / "empty_transforms.json", R"({"camera_angle_x": 0.7, "frames": []})");
  fs::create_directories(d / "pred");
  write_image(d / "pred/r_0.png", Image(8, 8, 3, 0.5f));
  FieldConfig fc;
  fc.grid = {2, 2, 8, 4, 16};
  fc.density_hidden = 8, fc.colour_hidden = 8;
  NerfModel model(fc, {8, 0.95f, 0.01f}, {-1, -1, -1}, {1, 1, 1}, 32, 3);
  model.save(d / "model.ngp");
  // A binding cache made by splatdeform itself.
  const test::ToolRun made =
      test::run_tool("splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D +
                         "deformed.ply --jacobian exact --bind-cache " + D + "cache.bind --quiet",
                     d.path());
  INFO(made.err);
  REQUIRE(made.code == 0);
  fs::remove(d / "deformed.ply");

  // Bad inputs, each crafted from a good one.
  std::string obj = test::read_bytes(d / "spot.obj");
  const auto v = obj.find("\nv ") + 3;
  test::write_text(d / "nan.obj", obj.substr(0, v) + "nan " + obj.substr(obj.find(' ', v) + 1));
  test::write_text(d / "inf.obj", obj.substr(0, v) + "1e999 " + obj.substr(obj.find(' ', v) + 1));
  std::string stl = "solid s\n";
  for (int k = 0; k < 6; ++k)
    stl += "facet normal 0 0 1\nouter loop\nvertex 0 0 " + std::to_string(k) + "\nvertex 1 0 " + std::to_string(k) +
           "\nvertex 0 1 " + std::to_string(k) + "\nendloop\nendfacet\n";
  test::write_text(d / "cut.stl", stl.substr(0, stl.size() - 40));  // mid-facet, no endsolid
  test::write_text(d / "overlap.obj", box_obj({{Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(0.5, 0.5, 0.5)},
                                               {Eigen::Vector3d(-0.5, -0.5, -0.5), Eigen::Vector3d(1, 1, 1)}}));
  test::write_text(d / "bad_json.json", "[{\"id\": 0, ");
  test::write_text(d / "singular.json",
                   R"([{"id": 0, "img_name": "v", "width": 32, "height": 32, "position": [0, 0, -3],
    "rotation": [[0, 0, 0], [0, 0, 0], [0, 0, 0]], "fx": 30, "fy": 30}])");
  test::write_text(d / "huge.json",
                   R"([{"id": 0, "img_name": "v", "width": 60000, "height": 60000, "position": [0, 0, -3],
    "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "fx": 30000, "fy": 30000}])");
  test::write_text(
      d / "lying.ply",
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
      "property float z\nproperty float f_dc_0\nproperty float opacity\nproperty float scale_0\n"
      "property float rot_0\nend_header\n0123456789");
  std::string ngp = test::read_bytes(d / "model.ngp");
  ngp[200] = static_cast<char>(ngp[200] ^ 0x04);  // a bit of the hash grid
  test::write_text(d / "flip.ngp", ngp);
  std::string bind = test::read_bytes(d / "cache.bind");
  bind[100] = static_cast<char>(bind[100] ^ 0x01);  // a bit of the first record
  test::write_text(d / "flip.bind", bind);
  std::string recipe = test::read_bytes(fs::path(SD_SOURCE_DIR) / "scenes/creature.json");
  recipe.replace(recipe.find("\"ra\": 0.16"), 10, "\"ra\": [1]");
  test::write_text(d / "bad_recipe.json", recipe);
  const std::string png = test::read_bytes(d / "a.png");
  test::write_text(d / "cut.png", png.substr(0, png.size() - 20));

  // Edit files (nerfedit, splatdeform --edit): bad cage data, a flipped checkpoint, no version.
  auto edit_file = [&](const std::string& scene, const std::string& inner) {
    return R"({"splatdeform_edit": 1, "scene": ")" + scene + R"(", "edits": [{"inner": ")" + inner +
           R"(", "outer": {"box": [[-1.5,-1.5,-1.5],[1.5,1.5,1.5]]}, "target": {"ops": [{"op": "translate", "by": [0.1,0,0]}]}}]})";
  };
  test::write_text(d / "e_nan.json", edit_file("model.ngp", "nan.obj"));
  test::write_text(d / "e_flip.json", edit_file("flip.ngp", "spot.obj"));
  test::write_text(d / "e_splat_nan.json", edit_file("scene.ply", "nan.obj"));
  test::write_text(d / "e_nover.json", R"({"scene": "model.ngp", "edits": []})");

  const std::string deform =
      "splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "edit.obj -o " + D + "out.ply ";
  const std::string render = "--render-dir " + D + "rd --cameras " + D;
  const std::vector<Case> cases = {
      // Bad data (exit 0 before).
      {"cagebuild " + D + "cut.stl --vertices 20 -o " + D + "c.obj --quiet", {"cut.stl"}, {"c.obj"}},
      {"cagebuild " + D + "nan.obj --vertices 20 -o " + D + "c.obj --quiet",
       {"nan.obj", "non-finite vertex coordinates (vertex "},
       {"c.obj"}},
      {"cagebuild " + D + "inf.obj --vertices 20 -o " + D + "c.obj --quiet",
       {"inf.obj", "non-finite vertex coordinates"},
       {"c.obj"}},
      {"cagetransfer --cage " + D + "nan.obj --harmonic y --target " + D + "spot.obj -o " + D + "t.ply --quiet",
       {"nan.obj", "non-finite vertex coordinates"},
       {"t.ply"}},
      {"cagetransfer --cage " + D + "spot.obj --harmonic y --target " + D + "nan.obj -o " + D + "t.ply --quiet",
       {"nan.obj", "non-finite vertex coordinates"},
       {"t.ply"}},
      {"meshdist " + D + "nan.obj " + D + "spot.obj --quiet", {"nan.obj", "non-finite vertex coordinates"}, {}},
      {"cageedit " + D + "nan.obj --op translate --by 1,0,0 -o " + D + "e.obj --quiet",
       {"nan.obj", "non-finite"},
       {"e.obj"}},
      {"cageedit " + D + "spot.obj --op translate -o " + D + "e.obj --quiet", {"--by"}, {"e.obj"}},
      {"cageedit " + D + "spot.obj --op rotate -o " + D + "e.obj --quiet", {"--angle"}, {"e.obj"}},
      {"cageedit " + D + "spot.obj --op rotate --angle nan -o " + D + "e.obj --quiet", {"--angle"}, {"e.obj"}, 2},
      {"splatrender " + D + "scene.ply --orbit 1 --width 16.5 --out " + D + "r --quiet", {"--width"}, {"r"}, 2},
      {"nerfeval --pred " + D + "pred --gt " + D + "empty_transforms.json", {"empty_transforms.json"}, {}},
      {"splatdeform " + D + "scene.ply --cage " + D + "spot.obj --target " + D + "nan.obj -o " + D + "out.ply --quiet",
       {"nan.obj"},
       {"out.ply"}},
      // Cages that are not simple closed surfaces.
      {"splatdeform " + D + "scene.ply --cage " + D + "overlap.obj --target " + D + "overlap.obj -o " + D +
           "out.ply --quiet",
       {"overlap.obj", "intersects itself"},
       {"out.ply"}},
      // Everything validated before anything is written.
      {deform + render + "bad_json.json --quiet", {"bad_json.json"}, {"out.ply"}},
      {deform + render + "singular.json --quiet", {"singular.json", "orthonormal"}, {"out.ply"}},
      {deform + render + "huge.json --quiet", {"huge.json", "60000x60000"}, {"out.ply", "rd"}},
      {deform + "--report " + D + "spot.obj/r.json --quiet", {"spot.obj is not a folder"}, {"out.ply"}},
      {"cageedit " + D + "spot.obj --op translate --by 1,0,0 -o " + D + "e.obj --report " + D + "pred --quiet",
       {"pred is a folder"},
       {"e.obj"}},
      // Lying headers and flipped bits.
      {"splatrender " + D + "lying.ply --orbit 1 --out " + D + "r --quiet", {"lying.ply"}, {"r"}},
      {"nerfrender " + D + "flip.ngp --orbit 1 --size 8 --out " + D + "nr --quiet", {"flip.ngp", "checksum"}, {"nr"}},
      {deform + "--jacobian exact --bind-cache " + D + "flip.bind --quiet", {"flip.bind", "checksum"}, {"out.ply"}},
      // Resource bounds.
      {"splatrender " + D + "scene.ply --orbit 1 --width 65536 --height 65536 --out " + D + "r --quiet",
       {"65536x65536", "GiB"},
       {"r"}},
      {"nerftrain " + D + "transforms.json -o " + D +
           "m.ngp --levels 32 --log2-table 24 --batch-rays 1048576 --march-steps 16384 --quiet",
       {"needs about"},
       {"m.ngp"}},
      // Messages that name the file or the value.
      {"makescene " + D + "bad_recipe.json --gaussians 100 -o " + D + "m.ply --quiet",
       {"bad_recipe.json", "(/primitives/1/ra)"},
       {"m.ply"}},
      {"splatsheet " + D + "cut.png " + D + "a.png -o " + D + "sheet.png", {"cut.png"}, {"sheet.png"}},
      {"cagebuild " + D + "spot.obj --vertices 20 --region indices:-1 -o " + D + "c.obj --quiet", {"-1"}, {"c.obj"}},
      {"nerftrain " + D + "transforms.json -o " + D + "m.ngp --lr -1 --quiet",
       {"--lr: must be a positive number, not -1"},
       {"m.ngp"},
       2},
      {"nerfedit " + D + "e_nan.json -o " + D + "ne --quiet",
       {"e_nan.json", "edits[0].inner", "nan.obj", "non-finite"},
       {"ne"}},
      {"nerfedit " + D + "e_flip.json -o " + D + "ne --quiet", {"flip.ngp", "checksum"}, {"ne"}},
      {"nerfedit " + D + "e_nover.json -o " + D + "ne --quiet", {"e_nover.json", "splatdeform_edit: missing"}, {"ne"}},
      {"splatdeform --edit " + D + "e_splat_nan.json -o " + D + "out.ply --quiet",
       {"e_splat_nan.json", "nan.obj"},
       {"out.ply"}},
  };
  run_cases(d, cases);
}

TEST_CASE("SIGTERM and SIGINT during a tool's run leave no temporary file and no partial output",
          "[tools][signal][robustness]") {
  test::TempDir d;
  const std::string D = d.path().string() + "/";
  // makescene writes a ~10 MB scene: signalled at several points of its run, it leaves either
  // nothing or the whole scene, and never a temporary file.
  int interrupted = 0;
  for (int sig : {SIGTERM, SIGINT})
    for (int ms : {50, 150, 300, 600}) {
      INFO("signal " << sig << " after " << ms << " ms");
      fs::remove(d / "s.ply");
      const pid_t pid = ::fork();
      REQUIRE(pid >= 0);
      if (pid == 0) {
        ::signal(SIGTERM, SIG_DFL), ::signal(SIGINT, SIG_DFL);  // Catch2's handlers are not the tool's
        const std::string tool = std::string(SD_TOOLS_DIR) + "/makescene";
        const std::string recipe = std::string(SD_SOURCE_DIR) + "/scenes/creature.json";
        const std::string out = D + "s.ply";
        ::execl(tool.c_str(), "makescene", recipe.c_str(), "--gaussians", "150000", "--mesh", (D + "s.obj").c_str(),
                "-o", out.c_str(), "--quiet", static_cast<char*>(nullptr));
        ::_exit(127);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(ms));
      ::kill(pid, sig);
      int status = 0;
      ::waitpid(pid, &status, 0);
      const bool finished = WIFEXITED(status) && WEXITSTATUS(status) == 0;
      interrupted += !finished;
      CHECK(temp_files(d.path()).empty());
      if (!finished) CHECK((WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) != 0)));
      if (fs::exists(d / "s.ply")) CHECK(read_gaussians(d / "s.ply").size() == 150000);
    }
  CHECK(interrupted > 0);  // the trials did interrupt the tool
}
