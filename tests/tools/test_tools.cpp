// The command-line tools end to end: outputs, reports, and one-line errors with a non-zero exit.
#include <catch2/catch.hpp>

#include <sd/core/coords/nested.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include "fixtures.h"
#include "support/cli.h"
#include <sd/splat/edit/apply.h>
#include "support/paths.h"
#include "support/view.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <map>
#include <sys/wait.h>

using namespace sd;
namespace fs = std::filesystem;

namespace {
using Run = test::ToolRun;
Run run(const std::string& args, const fs::path& dir) { return test::run_tool(args, dir); }
}  // namespace

TEST_CASE("splatrender renders an orbit with cameras.json and a report", "[tools]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 300;
  o.sh_degree = 1;
  write_gaussians(d / "s.ply", test::random_scene(o));
  const fs::path out = d / "out";
  const Run r = run("splatrender " + (d / "s.ply").string() + " --orbit 3 --width 64 --height 48 --out " + out.string() +
                        " --report " + (d / "r.json").string() + " --quiet",
                    d.path());
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  for (const char* f : {"orbit_000.png", "orbit_001.png", "orbit_002.png", "cameras.json"}) CHECK(fs::exists(out / f));
  const Image img = read_image(out / "orbit_001.png");
  CHECK(img.width == 64);
  CHECK(img.height == 48);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["frames"].size() == 3);
  CHECK(rep["gaussians"] == 300);
  // The written cameras render the same views again, as EXR this time.
  const Run r2 = run("splatrender " + (d / "s.ply").string() + " --cameras " + (out / "cameras.json").string() +
                         " --out " + (d / "again").string() + " --format exr --quiet",
                     d.path());
  REQUIRE(r2.code == 0);
  const Image exr = read_image(d / "again/orbit_001.exr");
  CHECK(exr.channels == 5);
  for (std::size_t p = 0; p < 64 * 48; ++p)
    for (int c = 0; c < 3; ++c)
      CHECK(quantize_u8(exr.data[5 * p + c]) == static_cast<int>(std::lround(img.data[3 * p + c] * 255)));
}

TEST_CASE("mip-splatting antialiasing: from the command line, the edit file or the scene's comment, the report says which",
          "[tools]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 200;
  o.sh_degree = 0;
  Gaussians g = test::random_scene(o);
  write_gaussians(d / "plain.ply", g);
  g.comments.push_back("SplatRenderMode: mip");
  write_gaussians(d / "mip.ply", g);
  auto render = [&](const std::string& scene, const std::string& flags) {
    const Run r = run("splatrender " + (d / scene).string() + " --orbit 1 --width 32 --height 32 --out " + (d / "out").string() +
                          " --report " + (d / "r.json").string() + " --quiet " + flags,
                      d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
    return std::pair(rep["antialiased"].get<bool>(), rep["antialiased_decided_by"].get<std::string>());
  };
  CHECK(render("mip.ply", "") == std::pair(true, std::string("scene comment")));
  CHECK(render("mip.ply", "--no-antialiased") == std::pair(false, std::string("command line")));
  CHECK(render("plain.ply", "") == std::pair(false, std::string("default")));
  CHECK(render("plain.ply", "--antialiased") == std::pair(true, std::string("command line")));
  const Run both = run("splatrender " + (d / "mip.ply").string() + " --orbit 1 --out " + (d / "x").string() +
                           " --antialiased --no-antialiased --quiet",
                       d.path());
  CHECK(both.code != 0);
  CHECK_THAT(both.err, Catch::Contains("excludes"));
  // An edit file's "render": {"antialiased": false} overrides the scene's comment; the command
  // line overrides the edit file.
  auto vec = [](double x, double y, double z) { return nlohmann::json::array({x, y, z}); };
  const nlohmann::json edit = {{"splatdeform_edit", 1},
                               {"scene", "mip.ply"},
                               {"edits", {{{"inner", {{"box", {vec(-1, -1, 1), vec(1, 1, 9)}}}},
                                           {"outer", {{"box", {vec(-2, -2, 0.5), vec(2, 2, 10)}}}},
                                           {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0.1, 0, 0)}}}}}}}}},
                               {"render", {{"cameras", {{"orbit", 1}, {"width", 32}, {"height", 32}}}, {"antialiased", false}}}};
  write_file_atomic(d / "edit.json", edit.dump());
  for (const std::string flags : {"", "--antialiased"}) {
    const Run r = run("splatdeform --edit " + (d / "edit.json").string() + " -o " + (d / "moved.ply").string() + " --report " +
                          (d / "e.json").string() + " --quiet " + flags,
                      d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const auto rep = nlohmann::json::parse(test::read_bytes(d / "e.json"));
    CHECK(rep["render"]["antialiased"] == !flags.empty());
    CHECK(rep["render"]["decided_by"] == (flags.empty() ? "edit file" : "command line"));
  }
  nlohmann::json bad = edit;
  bad["render"]["antialiased"] = "yes";
  write_file_atomic(d / "bad.json", bad.dump());
  const Run r = run("splatdeform --edit " + (d / "bad.json").string() + " -o " + (d / "bad.ply").string() + " --quiet", d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("render.antialiased: must be true or false"));
  CHECK(!fs::exists(d / "bad.ply"));
}

TEST_CASE("splatdeform --lattice: export the nodes, move them with cageedit, deform; affine moves exact", "[tools][deform][lattice]") {
  test::TempDir d;
  Rng rng(9);
  Gaussians g = test::random_gaussians(500, 1, rng);
  write_gaussians(d / "s.ply", g);
  const std::string s = (d / "s.ply").string();
  Run r = run("splatdeform " + s + " --lattice 4,3,5 --export-lattice " + (d / "lat.obj").string() + " --report " + (d / "e.json").string(), d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh lat = read_mesh(d / "lat.obj");
  CHECK(lat.V.rows() == 60);
  CHECK(lat.F.rows() == 0);  // nodes and lines only
  CHECK(test::read_bytes(d / "lat.obj").find("\nl ") != std::string::npos);
  // cageedit moves a lattice's nodes like a cage's: all of them by (0.3, −0.2, 0.1).
  r = run("cageedit " + (d / "lat.obj").string() + " --op translate --by 0.3,-0.2,0.1 -o " + (d / "moved.obj").string() + " --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* basis : {"trilinear", "bernstein"}) {
    INFO(basis);
    const fs::path out = d / (std::string(basis) + ".ply");
    r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-basis " + basis + " --lattice-target " + (d / "moved.obj").string() + " -o " +
                out.string() + " --report " + (d / "r.json").string() + " --quiet",
            d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Gaussians m = read_gaussians(out);
    const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
    std::size_t inside = 0;
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      const Eigen::Vector3d x = g.means.row(i).cast<double>().transpose();
      const bool in = (x.array() >= Eigen::Vector3d(rep["lattice"]["box"][0], rep["lattice"]["box"][1], rep["lattice"]["box"][2]).array()).all() &&
                      (x.array() <= Eigen::Vector3d(rep["lattice"]["box"][3], rep["lattice"]["box"][4], rep["lattice"]["box"][5]).array()).all();
      inside += in;
      const Eigen::Vector3d want = in ? Eigen::Vector3d(x + Eigen::Vector3d(0.3, -0.2, 0.1)) : x;
      CHECK((m.means.row(i).cast<double>().transpose() - want).norm() < 1e-5);
      CHECK(m.log_scales.row(i).isApprox(g.log_scales.row(i), 1e-5f));  // a translation: shapes kept
    }
    CHECK(rep["inside"].get<std::size_t>() == inside);
    CHECK(rep["lattice"]["basis"] == basis);
    CHECK(rep["det_j"]["min"].get<double>() == Approx(1).margin(1e-9));
  }
  // Refusals: the wrong node count, no target or export, a lattice with --cage.
  r = run("splatdeform " + s + " --lattice 4,4,5 --lattice-target " + (d / "moved.obj").string() + " -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("60 nodes, the 4,4,5 lattice has 80"));
  r = run("splatdeform " + s + " --lattice 4,3,5 -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("--lattice needs --export-lattice FILE"));
  r = run("splatdeform " + s + " --lattice 1,3,5 --export-lattice " + (d / "y.obj").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("2 to 256 nodes per axis"));
  r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-target " + (d / "moved.obj").string() + " -o " + (d / "x.ply").string() +
              " --render-dir " + (d / "rd").string() + " --cage-overlay",
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("--cage-overlay draws a cage's triangles"));
  CHECK(!fs::exists(d / "x.ply"));
  CHECK(!fs::exists(d / "y.obj"));
  // Every render image is in the path plan: an orbit view's after image that is the lattice
  // target (an input) is refused before anything is written, the target left as it was.
  fs::create_directories(d / "rd" / "after");
  fs::copy_file(d / "moved.obj", d / "rd" / "after" / "orbit_001.png");
  const std::string target_bytes = test::read_bytes(d / "rd" / "after" / "orbit_001.png");
  r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-target " + (d / "rd" / "after" / "orbit_001.png").string() + " -o " +
              (d / "x.ply").string() + " --render-dir " + (d / "rd").string() + " --orbit 2",
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("after image " + (d / "rd" / "after" / "orbit_001.png").string() + " is the --lattice-target"));
  CHECK(test::read_bytes(d / "rd" / "after" / "orbit_001.png") == target_bytes);
  CHECK(!fs::exists(d / "x.ply"));
  CHECK(!fs::exists(d / "rd" / "before"));
}

TEST_CASE("an edit file's lattice edit moves a splat scene; fields and cage fitting refuse it", "[tools][edit][lattice]") {
  test::TempDir d;
  Rng rng(13);
  Gaussians g = test::random_gaussians(400, 1, rng);
  write_gaussians(d / "s.ply", g);
  auto vec = [](double a, double b, double c) { return nlohmann::json::array({a, b, c}); };
  // A lattice over [-1, 1]³: the nodes with x ≥ 0 (a region, as cageedit takes it) move by +0.25 in y.
  nlohmann::json edit = {{"splatdeform_edit", 1},
                         {"scene", "s.ply"},
                         {"edits",
                          {{{"name", "lattice lift"},
                            {"lattice", {{"nodes", {3, 3, 3}}, {"box", {vec(-1, -1, -1), vec(1, 1, 1)}}}},
                            {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, 0.25, 0)}, {"region", "plane:1,0,0,-0.001"}}}}}}}}},
                         {"render", {{"cameras", {{"orbit", 1}, {"width", 32}, {"height", 32}}}}}};
  write_file_atomic(d / "lat.json", edit.dump());
  Run r = run("splatdeform --edit " + (d / "lat.json").string() + " -o " + (d / "out.ply").string() + " --report " + (d / "r.json").string() +
                  " --render-dir " + (d / "rd").string() + " --frames 2 --quiet",
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Gaussians m = read_gaussians(d / "out.ply");
  int inside = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d x = g.means.row(i).cast<double>().transpose();
    if ((x.array().abs() <= 1.0).all()) {
      ++inside;
      // Trilinear weights over a 3-node axis: the lift grows linearly from x = 0 (half way) to x ≥ 0 … the
      // nodes at x = 0 and x = 1 moved, those at x = −1 did not: dy = 0.25 · clamp(x + 1, 0, 1).
      const double dy = 0.25 * std::clamp(x.x() + 1.0, 0.0, 1.0);
      CHECK((m.means.row(i).cast<double>().transpose() - (x + Eigen::Vector3d(0, dy, 0))).norm() < 1e-5);
    } else {
      CHECK(m.means.row(i) == g.means.row(i));  // outside the box: untouched, to the bit
      CHECK(m.sh.row(i) == g.sh.row(i));
    }
  }
  CHECK(inside > 100);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["moved"].get<int>() > inside / 2);
  CHECK(fs::exists(d / "rd" / "frames"));
  // Without a box the lattice covers the scene's robust bounds, as --lattice does.
  edit["edits"][0]["lattice"].erase("box");
  edit["edits"][0]["target"] = {{"ops", {{{"op", "translate"}, {"by", vec(0.1, 0, 0)}}}}};
  write_file_atomic(d / "auto.json", edit.dump());
  r = run("splatdeform --edit " + (d / "auto.json").string() + " -o " + (d / "auto.ply").string() + " --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Gaussians a = read_gaussians(d / "auto.ply");
  const Lattice robust = robust_lattice(g, Eigen::Vector3i(3, 3, 3));
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d x = g.means.row(i).cast<double>().transpose();
    const Eigen::Vector3d want = robust.contains(x) ? Eigen::Vector3d(x + Eigen::Vector3d(0.1, 0, 0)) : x;
    CHECK((a.means.row(i).cast<double>().transpose() - want).norm() < 1e-5);
  }
  // A lattice edit with an inner cage, and cage fitting on a lattice edit, are refused.
  nlohmann::json bad = edit;
  bad["edits"][0]["inner"] = {{"box", {vec(-1, -1, -1), vec(1, 1, 1)}}};
  write_file_atomic(d / "bad.json", bad.dump());
  r = run("splatdeform --edit " + (d / "bad.json").string() + " -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("edits[0].inner: does not go with \"lattice\""));
  CHECK(!fs::exists(d / "x.ply"));
  // nerfedit, cagefit and the benchmarks take the file's nested-cage maps: a lattice edit is refused
  // there by name (edit_maps), while the splat chain takes it.
  const EditFile spec = read_edit_file(d / "lat.json");
  REQUIRE(spec.edits.size() == 1);
  CHECK(spec.edits[0].lattice.has_value());
  CHECK(spec.edits[0].inner.V.rows() == 27);
  CHECK_THROWS_WITH(edit_maps(spec), Catch::Contains("edits[0]: a lattice edit moves a splat scene (splatdeform --edit)"));
  CHECK(edit_chain(spec).size() == 1);
}

TEST_CASE("splatdeform reads and writes SPZ and compressed PLY, reporting what the format lost", "[tools][deform][formats]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 300;
  o.sh_degree = 1;
  o.depth_lo = 3.5, o.depth_hi = 4.5, o.spread = 0.1;
  const Gaussians scene = test::random_scene(o);
  write_gaussians(d / "s.spz", scene);
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  Mesh target = cage;
  target.V.col(0).array() += 0.3;
  write_mesh(d / "c.obj", cage);
  write_mesh(d / "t.obj", target);
  for (const char* out : {"out.spz", "out.compressed.ply", "out.ply"}) {
    INFO(out);
    const Run r = run("splatdeform " + (d / "s.spz").string() + " --cage " + (d / "c.obj").string() + " --target " +
                          (d / "t.obj").string() + " -o " + (d / out).string() + " --report " + (d / "r.json").string(),
                      d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const nlohmann::json j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
    const nlohmann::json& w = j["written"];
    const Gaussians back = read_gaussians(d / out);
    CHECK(back.size() == scene.size());
    CHECK(w["bytes"].get<std::uint64_t>() == fs::file_size(d / out));
    if (std::string(out) == "out.ply") {
      CHECK(w["format"] == "ply");
      CHECK(!w["lossy"].get<bool>());
      CHECK(!w.contains("errors"));
      // The deformed scene moved by the cage's +0.3 in x (read from SPZ: 1/4096 steps).
      CHECK((back.means.col(0) - scene.means.col(0)).mean() == Approx(0.3).margin(1e-3));
      continue;
    }
    CHECK(w["lossy"].get<bool>());
    CHECK(w["format"] == (std::string(out) == "out.spz" ? "spz" : "compressed-ply"));
    CHECK(w["errors"]["position"].get<double>() > 0);
    CHECK(w["errors"]["position"].get<double>() < 1e-2);
    CHECK_THAT(r.err, Catch::Contains(std::string("splatdeform: ") + (d / out).string() + ": " + w["format"].get<std::string>()));
    CHECK_THAT(r.err, Catch::Contains("largest errors: position"));
  }
  const Run bad = run("splatdeform " + (d / "s.spz").string() + " --cage " + (d / "c.obj").string() + " --target " +
                          (d / "t.obj").string() + " -o " + (d / "out.sog").string(),
                      d.path());
  CHECK(bad.code != 0);
  CHECK_THAT(bad.err, Catch::Contains("expected a .ply, .compressed.ply, .spz or .splat file"));
}

TEST_CASE("splatdeform --cage-overlay draws the rest cage before and the target after, and nothing else", "[tools][deform]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 300;
  o.sh_degree = 0;
  o.depth_lo = 3.5, o.depth_hi = 4.5, o.spread = 0.1;
  write_gaussians(d / "s.ply", test::random_scene(o));
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  Mesh target = cage;
  target.V.col(0).array() += 0.3;
  write_mesh(d / "c.obj", cage);
  write_mesh(d / "t.obj", target);
  auto deform = [&](const std::string& dir, const std::string& flags) {
    const Run r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "c.obj").string() + " --target " +
                          (d / "t.obj").string() + " -o " + (d / (dir + ".ply")).string() + " --render-dir " +
                          (d / dir).string() + " --orbit 1 --width 64 --height 64 --quiet " + flags,
                      d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
  };
  deform("plain", "");
  deform("wire", "--cage-overlay");
  std::string name;
  for (const auto& e : fs::directory_iterator(d / "plain" / "before")) name = e.path().filename().string();
  REQUIRE(!name.empty());
  for (const char* state : {"before", "after"}) {
    const Image a = read_image(d / "plain" / state / name), b = read_image(d / "wire" / state / name);
    REQUIRE(a.data.size() == b.data.size());
    std::size_t changed = 0, magenta = 0;
    for (int y = 0; y < a.height; ++y)
      for (int x = 0; x < a.width; ++x) {
        bool differs = false;
        for (int c = 0; c < 3; ++c) differs = differs || a.at(x, y, c) != b.at(x, y, c);
        changed += differs;
        magenta += differs && b.at(x, y, 0) == 1.0f && b.at(x, y, 1) == 0.0f && b.at(x, y, 2) == 1.0f;
      }
    INFO(state << ": " << changed << " pixels changed, " << magenta << " to magenta");
    CHECK(changed > 50);
    CHECK(magenta == changed);  // the wireframe and nothing else
  }
  // The two wireframes differ: the target is the moved cage.
  CHECK(read_image(d / "wire" / "before" / name).data != read_image(d / "wire" / "after" / name).data);
  const Run r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "c.obj").string() + " --target " +
                        (d / "t.obj").string() + " -o " + (d / "x.ply").string() + " --cage-overlay --quiet",
                    d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("--cage-overlay draws on the before/after renders: give --render-dir DIR"));
  CHECK(!fs::exists(d / "x.ply"));
}

TEST_CASE("OpenImageIO is loaded only by a tool that reads or writes an image", "[tools][image]") {
  // SD_IMAGE_MODULE, when set, is the only place the image module is looked for: a missing one
  // leaves mesh-only work untouched and turns an image write into a one-line error.
  test::TempDir d;
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                               Eigen::Vector3d::Constant(1), 0.2);
  write_mesh(d / "ball.off", m);
  const std::string no_module = "SD_IMAGE_MODULE=" + (d / "absent.so").string() + " ";
  std::string cmd = no_module + SD_TOOLS_DIR "/cagebuild " + (d / "ball.off").string() + " --vertices 20 -o " +
                    (d / "cage.obj").string() + " --quiet 2> " + (d / "e1.txt").string();
  int status = std::system(cmd.c_str());
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK(read_mesh(d / "cage.obj").V.rows() == 20);
  test::RandomSceneOptions o;
  o.count = 50;
  write_gaussians(d / "s.ply", test::random_scene(o));
  cmd = no_module + SD_TOOLS_DIR "/splatrender " + (d / "s.ply").string() + " --orbit 1 --width 16 --height 16 --out " +
        (d / "o").string() + " --quiet 2> " + (d / "e2.txt").string();
  status = std::system(cmd.c_str());
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  const std::string err = test::read_bytes(d / "e2.txt");
  CHECK(err.find("libsd_image_oiio.so") != std::string::npos);
  CHECK(err.find("absent.so") != std::string::npos);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "o/orbit_000.png"));
  // The same render with the module found next to the tool writes the image.
  const Run ok = run("splatrender " + (d / "s.ply").string() + " --orbit 1 --width 16 --height 16 --out " + (d / "o").string() +
                         " --quiet",
                     d.path());
  CHECK(ok.code == 0);
  CHECK(read_image(d / "o/orbit_000.png").width == 16);
}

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
           {"splatdeform " + t + " --auto-cage 20 -o " + o + ".ply --axis-step inf", "--axis-step: must be a positive number, not inf"},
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
  const Mesh ball = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                                  Eigen::Vector3d::Constant(1), 0.25);
  write_mesh(d / "ball.obj", ball);
  test::write_text(d / "wrong.json", R"({"vertices": "x"})");
  const std::vector<std::pair<std::string, std::string>> regions = {
      {"indices:-1", "region 'indices:-1': '-1' is not a vertex index"},
      {"indices:" + (d / "absent.txt").string(), "absent.txt is neither a list of vertex indices nor a file"},
      {"indices:" + (d / "wrong.json").string(), "wrong.json: the vertex indices must be a list"}};
  for (const auto& [spec, message] : regions) {
    r = run("cageedit " + (d / "ball.obj").string() + " --op translate --by 1,0,0 --region " + spec + " -o " + (d / "e.obj").string(), d.path());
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
  r = run("splatrender " + (d / "small.ply").string() + " --orbit 1 --width 65536 --height 65536 --out " + (d / "huge").string(), d.path());
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("a 65536x65536 image needs about 256.0 GiB, more than the") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "huge"));
  r = run("splatrender " + (d / "bad.ply").string() + " --out " + (d / "o").string(), d.path());
  CHECK(r.code != 0);  // neither --cameras nor --orbit
  // Invalid values: splatrender names its flag that skips them; splatdeform, which has none, does not.
  test::write_text(d / "nan.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                                  "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\n"
                                  "property float scale_0\nproperty float scale_1\nproperty float scale_2\nproperty float rot_0\n"
                                  "property float rot_1\nproperty float rot_2\nproperty float rot_3\nend_header\n"
                                  "nan 0 1 0 0 0 0 -3 -3 -3 1 0 0 0\n");
  r = run("splatrender " + (d / "nan.ply").string() + " --orbit 1 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("1 Gaussians have NaN/Inf values (first: vertex 0); use --drop-invalid to skip them") != std::string::npos);
  r = run("splatdeform " + (d / "nan.ply").string() + " --auto-cage 20 --export-cage " + (d / "c.obj").string(), d.path());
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

TEST_CASE("makescene is deterministic and writes a scene plus its closed mesh", "[tools][slow]") {
  test::TempDir d;
  const std::string recipe = std::string(SD_SOURCE_DIR) + "/scenes/creature.json";
  for (const char* name : {"a", "b"}) {
    const Run r = run("makescene " + recipe + " -o " + (d / (std::string(name) + ".ply")).string() +
                          " --gaussians 20000 --quiet",
                      d.path());
    REQUIRE(r.code == 0);
  }
  CHECK(test::read_bytes(d / "a.ply") == test::read_bytes(d / "b.ply"));
  const Gaussians g = read_gaussians(d / "a.ply");
  CHECK(g.size() == 20000);
  CHECK(g.sh_degree >= 1);
  CHECK(fs::exists(d / "a.obj"));
}

TEST_CASE("cagebuild builds a verified cage and reports it", "[tools]") {
  test::TempDir d;
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.25; },
                               Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.06);
  write_mesh(d / "torus.off", m);
  const Run r = run("cagebuild " + (d / "torus.off").string() + " --vertices 64 --verify -o " + (d / "cage.obj").string() +
                        " --report " + (d / "r.json").string() + " --quiet",
                    d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh cage = read_mesh(d / "cage.obj");
  CHECK(cage.V.rows() == 64);
  CHECK(check_mesh(cage).is_closed_outward_manifold());
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["verification"]["ok"] == true);
  CHECK(rep["cage_vertices"] == 64);
  // Measured when this was written: Hausdorff 4.8 % of the diagonal, mean 1.0 %, volume ratio
  // 1.20, 75 tightening moves; the bounds leave room for small changes only.
  CHECK(rep["distances"]["hausdorff_relative"].get<double>() > 0);
  CHECK(rep["distances"]["hausdorff_relative"].get<double>() < 0.06);
  CHECK(rep["distances"]["mean_relative"].get<double>() < 0.013);
  CHECK(rep["distances"]["volume_ratio"].get<double>() > 1);
  CHECK(rep["distances"]["volume_ratio"].get<double>() < 1.3);
  CHECK(rep["tighten_moves"].get<int>() >= 40);
  CHECK(rep["stop_reason"] == "target reached");
}

TEST_CASE("cagebuild rejects bad input with one-line errors", "[tools][errors]") {
  test::TempDir d;
  test::write_text(d / "empty.obj", "");
  Run r = run("cagebuild " + (d / "empty.obj").string() + " -o " + (d / "c.obj").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("no faces") != std::string::npos);
  test::write_text(d / "garbage.off", "OFF\nthis is not a mesh\n");
  r = run("cagebuild " + (d / "garbage.off").string() + " -o " + (d / "c.obj").string(), d.path());
  CHECK(r.code == 1);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                               Eigen::Vector3d::Constant(1), 0.25);
  write_mesh(d / "s.obj", m);
  r = run("cagebuild " + (d / "s.obj").string() + " --vertices 100000 -o " + (d / "c.obj").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("requested but the input has only") != std::string::npos);
  Mesh open = m;
  open.F = m.F.topRows(m.F.rows() - 2);
  write_mesh(d / "open.obj", open);
  r = run("cagebuild " + (d / "open.obj").string() + " --proxy off -o " + (d / "c.obj").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("boundary edges") != std::string::npos);
  CHECK_FALSE(fs::exists(d / "c.obj"));
  // With the default --proxy auto the open mesh gets an offset proxy and a verified cage.
  r = run("cagebuild " + (d / "open.obj").string() + " --vertices 40 --proxy-offset 0.04 --verify --quiet -o " +
              (d / "c.obj").string(),
          d.path());
  INFO(r.err);
  CHECK(r.code == 0);
  CHECK(fs::exists(d / "c.obj"));
}

TEST_CASE("cagebuild keeps a messy mesh's proxy within its vertex budget", "[tools]") {
  test::TempDir d;
  // An open sphere (two faces missing): caged through the offset proxy.
  Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                         Eigen::Vector3d::Constant(1), 0.1);
  m.F = m.F.topRows(m.F.rows() - 2).eval();
  write_mesh(d / "open.obj", m);
  auto build = [&](const std::string& budget) {
    const Run r = run("cagebuild " + (d / "open.obj").string() + " --vertices 40 --proxy-offset 0.02 " + budget +
                          " --verify --quiet -o " + (d / "c.obj").string() + " --report " + (d / "r.json").string(),
                      d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    return nlohmann::json::parse(test::read_bytes(d / "r.json"));
  };
  // No budget: the 2 % proxy (about 11k vertices on this sphere).
  const auto fine = build("--proxy-budget 0");
  CHECK(fine["proxy"]["vertex_budget"] == 0);
  CHECK(fine["proxy"]["coarsened"].get<double>() == 1.0);
  const double v0 = fine["proxy"]["vertices"].get<double>();
  REQUIRE(v0 > 8000);
  // A budget of 2500: ε about twice as large, about that many vertices, every guarantee kept.
  const auto coarse = build("--proxy-budget 2500");
  CHECK(coarse["proxy"]["vertex_budget"] == 2500);
  CHECK(coarse["proxy"]["coarsened"].get<double>() > 1.5);
  CHECK(coarse["proxy"]["offset"].get<double>() ==
        Approx(coarse["proxy"]["coarsened"].get<double>() * fine["proxy"]["offset"].get<double>()));
  CHECK(coarse["proxy"]["vertices"].get<double>() > 1750);
  CHECK(coarse["proxy"]["vertices"].get<double>() < 3250);
  CHECK(coarse["verification"]["ok"] == true);
  CHECK(coarse["cage_vertices"] == 40);
  // The default: 40 per cage vertex, at least 10,000.
  const auto dflt = build("");
  CHECK(dflt["proxy"]["vertex_budget"] == 10000);
  CHECK(dflt["proxy"]["vertices"].get<double>() < 13000);
}

TEST_CASE("cagebuild --region builds a partial cage around the selected part only", "[tools]") {
  test::TempDir d;
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                               Eigen::Vector3d::Constant(1), 0.1);
  write_mesh(d / "s.obj", m);
  const Run r = run("cagebuild " + (d / "s.obj").string() + " --region sphere:0.8,0,0,0.45 --vertices 30 --proxy-offset 0.05" +
                        " --verify --quiet -o " + (d / "part.obj").string(),
                    d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh cage = read_mesh(d / "part.obj");
  CHECK(cage.V.rows() == 30);
  CHECK(check_mesh(cage).is_closed_outward_manifold());
  // The cage envelops the region (around x = 0.8), not the whole sphere.
  CHECK(cage.V.col(0).minCoeff() > 0.0);
}

TEST_CASE("cagebuild cages a 3DGS scene through the union of its ellipsoids", "[tools][splat]") {
  test::TempDir d;
  // Gaussians scattered over a torus, flattened along its surface.
  Rng rng(11);
  Gaussians g;
  g.resize(1500, 0);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const double u = rng.uniform(0, 2 * M_PI), v = rng.uniform(0, 2 * M_PI);
    g.means.row(i) << static_cast<float>((0.6 + 0.25 * std::cos(v)) * std::cos(u)), static_cast<float>(0.25 * std::sin(v)),
        static_cast<float>((0.6 + 0.25 * std::cos(v)) * std::sin(u));
    g.log_scales.row(i) << std::log(0.04f), std::log(0.04f), std::log(0.01f);
    g.opacity_logits(i) = 1.0f;
  }
  write_gaussians(d / "torus.ply", g);
  const Run r = run("cagebuild " + (d / "torus.ply").string() + " --vertices 80 --splat-resolution 40 --verify -o " + (d / "cage.obj").string() +
                        " --report " + (d / "r.json").string() + " --quiet",
                    d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh cage = read_mesh(d / "cage.obj");
  CHECK(cage.V.rows() == 80);
  const MeshReport rep = check_mesh(cage);
  CHECK(rep.is_closed_outward_manifold());
  const auto j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(j["verification"]["ok"] == true);
  CHECK(j["verification"]["gaussian_centres_outside"] == 0);
  CHECK(j["splat_proxy"]["selected"] == 1500);
  CHECK(j["splat_proxy"]["centres_enclosed"] == 1500);
  // The default budget (40 x 80, at least 15000 vertices): this fine surface exceeds it, so the
  // collapse ran on a coarsened one — around the same fine union the verification checks.
  CHECK(j["splat_proxy"]["vertex_budget"] == 15000);
  CHECK(j["splat_proxy"]["surface_coarsening"].get<int>() >= 2);
  CHECK(j["splat_proxy"]["proxy_vertices"].get<long>() <= 15000);
  // Independently: every centre inside the cage, and the torus hole stays open (genus 1 cage).
  CHECK(winding_numbers(cage, g.means.cast<double>()).minCoeff() > 0.5);
  CHECK(winding_number(cage, Eigen::Vector3d::Zero()) < 0.5);
  // No budget: the fine surface; a fixed factor: that one.
  auto build = [&](const std::string& flags, const std::string& name) {
    const Run b = run("cagebuild " + (d / "torus.ply").string() + " --vertices 80 --splat-resolution 40 " + flags + " --verify -o " +
                          (d / (name + ".obj")).string() + " --report " + (d / (name + ".json")).string() + " --quiet",
                      d.path());
    INFO(b.err);
    REQUIRE(b.code == 0);
    CHECK(winding_numbers(read_mesh(d / (name + ".obj")), g.means.cast<double>()).minCoeff() > 0.5);
    return nlohmann::json::parse(test::read_bytes(d / (name + ".json")));
  };
  const auto fine = build("--splat-budget 0", "fine");
  CHECK(fine["splat_proxy"]["surface_coarsening"] == 1);
  CHECK(fine["splat_proxy"]["vertex_budget"] == 0);
  CHECK(fine["splat_proxy"]["proxy_vertices"].get<long>() > 15000);
  CHECK(fine["splat_proxy"]["surface_level"].get<double>() == Approx(fine["splat_proxy"]["offset"].get<double>()));
  CHECK(fine["verification"]["ok"] == true);
  const auto three = build("--splat-coarsen 3", "three");
  CHECK(three["splat_proxy"]["surface_coarsening"] == 3);
  CHECK(three["splat_proxy"]["surface_grid_step"].get<double>() == Approx(3 * three["splat_proxy"]["grid_step"].get<double>()));
  CHECK(three["splat_proxy"]["proxy_vertices"].get<long>() < fine["splat_proxy"]["proxy_vertices"].get<long>() / 4);
  CHECK(three["verification"]["ok"] == true);
}

TEST_CASE("cagebuild cages polygons and mask outlines, with an SVG overlay", "[tools][cage2d]") {
  test::TempDir d;
  // A spiral band as an x y list: its coarse cage overlaps itself, so CSIR runs.
  std::string xy = "# spiral\n";
  std::vector<Eigen::Vector2d> out, in;
  for (int i = 0; i <= 150; ++i) {
    const double t = 2 * M_PI * 2.5 * i / 150, r = 1 + t / (2 * M_PI);
    out.emplace_back((r + 0.25) * std::cos(t), (r + 0.25) * std::sin(t));
    in.emplace_back((r - 0.25) * std::cos(t), (r - 0.25) * std::sin(t));
  }
  out.insert(out.end(), in.rbegin(), in.rend());
  for (const auto& p : out) xy += std::to_string(p.x()) + " " + std::to_string(p.y()) + "\n";
  test::write_text(d / "spiral.txt", xy);
  Run r = run("cagebuild " + (d / "spiral.txt").string() + " --vertices 20 --verify -o " + (d / "cage.obj").string() +
                  " --overlay " + (d / "o.svg").string() + " --report " + (d / "r.json").string() + " --quiet",
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  auto j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(j["dimension"] == 2);
  CHECK(j["verification"]["ok"] == true);
  CHECK(j["csir"]["lenses_removed"].get<int>() >= 1);
  CHECK(j["csir"]["fell_back_to_refusal"] == false);
  CHECK(j["cage_vertices"].get<long>() == j["coarse_vertices"].get<long>() + j["csir"]["vertices_added"].get<long>());
  // Measured: Hausdorff 7.3 % of the diagonal, area ratio 1.76.
  CHECK(j["distances"]["hausdorff_relative"].get<double>() > 0);
  CHECK(j["distances"]["hausdorff_relative"].get<double>() < 0.09);
  CHECK(j["distances"]["area_ratio"].get<double>() > 1);
  CHECK(j["distances"]["area_ratio"].get<double>() < 2.0);
  CHECK(test::read_bytes(d / "o.svg").find("<polygon") != std::string::npos);
  CHECK(read_text_file(d / "cage.obj").find("\nl ") != std::string::npos);
  // A mask image: dark cross on white.
  Image img(90, 90, 3, 1.0f);
  for (int y = 0; y < 90; ++y)
    for (int x = 0; x < 90; ++x)
      if ((x > 40 && x < 50 && y > 5 && y < 85) || (y > 40 && y < 50 && x > 5 && x < 85))
        for (int c = 0; c < 3; ++c) img.at(x, y, c) = 0.0f;
  write_image(d / "mask.png", img);
  r = run("cagebuild " + (d / "mask.png").string() + " --vertices 12 --verify -o " + (d / "mask.txt").string() + " --report " +
              (d / "m.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  j = nlohmann::json::parse(test::read_bytes(d / "m.json"));
  CHECK(j["mask"]["dark_foreground"] == true);
  CHECK(j["cage_vertices"] == 12);
  CHECK(j["verification"]["ok"] == true);
  // Bad 2D requests: one-line errors.
  r = run("cagebuild " + (d / "mask.png").string() + " --vertices 12 -o " + (d / "mask.off").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("2D cage is written as") != std::string::npos);
  r = run("cagebuild " + (d / "spiral.txt").string() + " --vertices 20 --overlay " + (d / "o.png").string() + " -o " +
              (d / "early.obj").string(),
          d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("overlay is written as .svg") != std::string::npos);
  CHECK_FALSE(fs::exists(d / "early.obj"));  // refused before anything is written
  r = run("cagebuild " + (d / "spiral.txt").string() + " --vertices 100000 -o " + (d / "c.obj").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("polygon has only 302") != std::string::npos);
}

namespace {
// A bar of Gaussians along x (a limb to bend), SH degree 1, with extra properties to keep.
Gaussians limb_scene() {
  Rng rng(21);
  Gaussians g;
  g.resize(2000, 1);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const double x = rng.uniform(-1, 1), a = rng.uniform(0, 2 * M_PI), r = 0.18 * std::sqrt(rng.uniform());
    g.means.row(i) << static_cast<float>(x), static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a));
    g.log_scales.row(i) << std::log(0.03f), std::log(0.02f), std::log(0.01f);
    g.rotations.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal());
    g.opacity_logits(i) = 2.0f;
    for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.3 * rng.normal());
  }
  ExtraProperty label{"label", PlyType::UInt8, {}};
  ExtraProperty weight{"training_weight", PlyType::Float32, {}};
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    label.values.push_back(static_cast<double>(i % 7));
    weight.values.push_back(static_cast<double>(static_cast<float>(0.25 * (i % 5))));
  }
  g.extras = {label, weight};
  return g;
}
}  // namespace

TEST_CASE("splatdeform: auto cage, scripted edits, deformed scene, before/after sheets, binding cache", "[tools][deform]") {
  test::TempDir d;
  const Gaussians g = limb_scene();
  write_gaussians(d / "limb.ply", g);
  const std::string scene = (d / "limb.ply").string(), cage = (d / "cage.obj").string();
  Run r = run("splatdeform " + scene + " --auto-cage 60 --splat-resolution 40 --export-cage " + cage + " --report " + (d / "auto.json").string() +
                  " --quiet",
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh c = read_mesh(cage);
  CHECK(c.V.rows() == 60);
  CHECK(check_mesh(c).is_closed_outward_manifold());
  const auto auto_report = nlohmann::json::parse(test::read_bytes(d / "auto.json"))["auto_cage"];
  CHECK(auto_report["centres_outside"] == 0);
  CHECK(auto_report["proxy_vertex_budget"] == 15000);  // 40 x 60, at least 15000
  CHECK(auto_report["proxy_vertices"].get<long>() <= 15000);
  CHECK(auto_report["proxy_surface_coarsening"].get<int>() >= 1);
  CHECK(winding_numbers(c, g.means.cast<double>()).minCoeff() > 0.5);

  // A translation of the whole cage moves every Gaussian by it and changes nothing else.
  r = run("cageedit " + cage + " --op translate --by 0.5,-0.25,0 -o " + (d / "moved.obj").string() + " --quiet", d.path());
  REQUIRE(r.code == 0);
  r = run("splatdeform " + scene + " --cage " + cage + " --target " + (d / "moved.obj").string() + " -o " + (d / "moved.ply").string() +
              " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Gaussians m = read_gaussians(d / "moved.ply"), in = read_gaussians(d / "limb.ply");
  REQUIRE(m.size() == g.size());
  CHECK(m.sh_degree == 1);
  CHECK(m.source_format == in.source_format);
  REQUIRE(m.extras.size() == in.extras.size());  // nx ny nz (INRIA layout), label, training_weight
  for (std::size_t k = 0; k < in.extras.size(); ++k) {
    CHECK(m.extras[k].name == in.extras[k].name);
    CHECK(m.extras[k].type == in.extras[k].type);
    CHECK(m.extras[k].values == in.extras[k].values);
  }
  CHECK(std::any_of(m.extras.begin(), m.extras.end(), [](const ExtraProperty& e) { return e.name == "label" && e.type == PlyType::UInt8; }));
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    CHECK((m.means.row(i) - g.means.row(i) - Eigen::RowVector3f(0.5f, -0.25f, 0)).norm() < 1e-5);
    CHECK((covariance(m, i) - covariance(g, i)).norm() <= 1e-5 * covariance(g, i).norm());
    CHECK((m.sh.row(i) - g.sh.row(i)).cwiseAbs().maxCoeff() < 1e-5);
  }

  // Bend the +x half up by 60° about z, render before/after, cache the binding.
  r = run("cageedit " + cage + " --op bend --region plane:1,0,0,0 --axis z --along x --center 0,0,0 --angle 60 -o " +
              (d / "bent.obj").string() + " --report " + (d / "edit.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto ej = nlohmann::json::parse(test::read_bytes(d / "edit.json"));
  CHECK(ej["selected"].get<int>() > 10);
  CHECK(ej["selected"].get<int>() < 60);
  const std::string deform = "splatdeform " + scene + " --cage " + cage + " --target " + (d / "bent.obj").string() + " --bind-cache " +
                             (d / "limb.bind").string() + " --quiet";
  r = run(deform + " -o " + (d / "bent.ply").string() + " --render-dir " + (d / "renders").string() +
              " --orbit 2 --width 64 --height 48 --report " + (d / "r.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(j["inside"] == 2000);
  CHECK(j["inverted"] == 0);
  CHECK(j["binding"]["cache_written"] == true);
  CHECK(j["det_j"]["min"].get<double>() > 0.25);  // the inner side of a 60° bend is compressed, never inverted
  REQUIRE(j["frames"].size() == 2);
  for (const auto& f : j["frames"]) {
    CHECK(f["mean_abs_change"].get<double>() > 0.001);  // the bend is visible
    const Image sheet = read_image(f["sheet"].get<std::string>());
    CHECK(sheet.width > 2 * 64);
    CHECK(fs::exists(f["before"].get<std::string>()));
    CHECK(fs::exists(f["after"].get<std::string>()));
  }
  // The bent half rose: Gaussians near x = 1 now sit well above the axis.
  const Gaussians b = read_gaussians(d / "bent.ply");
  double tip_y = 0;
  int tips = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i)
    if (g.means(i, 0) > 0.9) tip_y += b.means(i, 1), ++tips;
  REQUIRE(tips > 20);
  CHECK(tip_y / tips > 0.4);
  // Second run reads the cache and gives the same file.
  r = run(deform + " -o " + (d / "bent2.ply").string() + " --report " + (d / "r2.json").string(), d.path());
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "r2.json"))["binding"]["cache_read"] == true);
  CHECK(test::read_bytes(d / "bent.ply") == test::read_bytes(d / "bent2.ply"));
  // Green coordinates: the MVC cache is for another basis and is refused; a new one works.
  r = run(deform + " -o " + (d / "green.ply").string() + " --coords green", d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("another rest cage") != std::string::npos);
  r = run("splatdeform " + scene + " --cage " + cage + " --target " + (d / "moved.obj").string() + " --coords green -o " +
              (d / "green.ply").string() + " --report " + (d / "rg.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "rg.json"))["coords"] == "green");
  const Gaussians gm = read_gaussians(d / "green.ply");
  for (Eigen::Index i = 0; i < g.size(); ++i)
    CHECK((gm.means.row(i) - g.means.row(i) - Eigen::RowVector3f(0.5f, -0.25f, 0)).norm() < 1e-5);  // a translation is a similarity
}

TEST_CASE("splatdeform and cageedit refuse bad input with one-line errors", "[tools][deform][errors]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const Mesh cage = mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(p.y(), p.z()) + std::max(std::abs(p.x()) - 1.2, 0.0) - 0.35; },
                                  Eigen::Vector3d(-1.7, -0.6, -0.6), Eigen::Vector3d(1.7, 0.6, 0.6), 0.15);
  write_mesh(d / "cage.obj", cage);
  Mesh fewer = cage;
  fewer.V = cage.V.topRows(cage.V.rows() - 1);
  fewer.F.resize(0, 3);
  write_file_atomic(d / "fewer.obj", [&] {
    std::string s;
    for (Eigen::Index i = 0; i < fewer.V.rows(); ++i)
      s += "v " + std::to_string(fewer.V(i, 0)) + " " + std::to_string(fewer.V(i, 1)) + " " + std::to_string(fewer.V(i, 2)) + "\n";
    s += "f 1 2 3\n";
    return s;
  }());
  const std::string scene = (d / "limb.ply").string(), c = (d / "cage.obj").string();
  auto expect_error = [&](const std::string& args, const std::string& text) {
    const Run r = run(args, d.path());
    INFO(args << "\n" << r.err);
    CHECK(r.code != 0);
    CHECK(r.err.find(text) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  };
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + (d / "fewer.obj").string() + " -o " + (d / "o.ply").string(),
               "fewer.obj has " + std::to_string(cage.V.rows() - 1) + " vertices, " + c + " has " + std::to_string(cage.V.rows()));
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c + " -o " + scene, "inputs are never overwritten");
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c, "--target FILE -o OUT");
  Mesh open = cage;
  open.F = cage.F.topRows(cage.F.rows() - 1);
  write_mesh(d / "open.obj", open);
  expect_error("splatdeform " + scene + " --cage " + (d / "open.obj").string() + " --target " + (d / "open.obj").string() + " -o " +
                   (d / "o.ply").string(),
               "closed, manifold");
  write_file_atomic(d / "junk.bind", "not a binding at all, just some bytes to fill the header out to sixty-four");
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c + " -o " + (d / "o.ply").string() + " --bind-cache " +
                   (d / "junk.bind").string(),
               "wrong magic");
  expect_error("splatdeform " + scene + " --auto-cage 50", "--export-cage");
  expect_error("cageedit " + c + " --op twist --region sphere:9,9,9,0.1 --angle 30 -o " + (d / "e.obj").string(), "selects no cage vertex");
  expect_error("cageedit " + c + " --op bend --region plane:1,0,0,0 --along x --center 5,0,0 --angle 30 -o " + (d / "e.obj").string(),
               "move the centre");
  expect_error("cageedit " + c + " --op rotate --axis 1,2 --angle 30 -o " + (d / "e.obj").string(), "--axis '1,2'");
  expect_error("cageedit " + c + " --op scale --factor 2 --region cone:1,2 -o " + (d / "e.obj").string(), "unknown kind 'cone'");
  // An op without its parameter, a parameter of another op, a non-finite angle: refused, not a no-op.
  expect_error("cageedit " + c + " --op translate -o " + (d / "e.obj").string(), "--op translate needs --by");
  expect_error("cageedit " + c + " --op rotate --axis z -o " + (d / "e.obj").string(), "--op rotate needs --angle");
  expect_error("cageedit " + c + " --op scale --factor 2 --by 1,0,0 -o " + (d / "e.obj").string(), "--by does not apply to --op scale");
  expect_error("cageedit " + c + " --op rotate --axis z --angle nan -o " + (d / "e.obj").string(), "--angle: must be a finite number, not nan");
  expect_error("cageedit " + c + " --op twist --axis z --angle inf -o " + (d / "e.obj").string(), "--angle: must be a finite number, not inf");
  CHECK_FALSE(fs::exists(d / "e.obj"));
  expect_error("cageedit " + c + " --op scale --factor 2 -o " + c, "is the input cage");
  CHECK(!fs::exists(d / "o.ply"));
  CHECK(!fs::exists(d / "e.obj"));
}

TEST_CASE("cageedit and the edit file take SuperSplat's frame: (x, y, z) there is (-x, -y, z) here", "[tools][deform][frame]") {
  test::TempDir d;
  const Mesh cage = box_mesh(Eigen::Vector3d(0.2, -0.4, 0.1), Eigen::Vector3d(1.3, 0.5, 0.9));
  write_mesh(d / "c.obj", cage);
  const std::string c = (d / "c.obj").string();
  // The README's mapping: splat-transform's -r x,y,z is Rz(z)·Ry(−y)·Rx(−x) in file coordinates,
  // -t a,b,c moves by (−a, −b, c).
  const double rx = 10, ry = 25, rz = -40;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(rz * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(-ry * M_PI / 180, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-rx * M_PI / 180, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  REQUIRE(run("cageedit " + c + " --frame playcanvas --op rotate --euler 10,25,-40 --center 0,0,0 -o " + (d / "r.obj").string() + " --quiet",
              d.path())
              .code == 0);
  REQUIRE(run("cageedit " + c + " --frame playcanvas --op translate --by 0.1,0.2,0.3 -o " + (d / "t.obj").string() + " --quiet", d.path())
              .code == 0);
  // A region typed there: the box x in [−1.4, −0.7] of SuperSplat is x in [0.7, 1.4] here.
  REQUIRE(run("cageedit " + c + " --frame playcanvas --op translate --by 0,0,1 --region box:-1.4,-1,-1,-0.7,1,1 -o " +
                  (d / "g.obj").string() + " --quiet",
              d.path())
              .code == 0);
  const Mesh r = read_mesh(d / "r.obj"), t = read_mesh(d / "t.obj"), g = read_mesh(d / "g.obj");
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    const Eigen::Vector3d v = cage.V.row(i).transpose();
    CHECK((r.V.row(i).transpose() - R * v).norm() < 1e-5);
    CHECK((t.V.row(i).transpose() - (v + Eigen::Vector3d(-0.1, -0.2, 0.3))).norm() < 1e-6);
    CHECK(g.V(i, 2) == Approx(v.z() + (v.x() >= 0.7 ? 1.0 : 0.0)).margin(1e-9));
  }
  // --frame file (the default) is the file's own frame.
  REQUIRE(run("cageedit " + c + " --op translate --by 0.1,0.2,0.3 -o " + (d / "f.obj").string() + " --quiet", d.path()).code == 0);
  CHECK((read_mesh(d / "f.obj").V.row(0) - cage.V.row(0) - Eigen::RowVector3d(0.1, 0.2, 0.3)).norm() < 1e-6);
  const Run bad = run("cageedit " + c + " --op translate --by 1,0,0 --euler 1,2,3 -o " + (d / "x.obj").string(), d.path());
  CHECK(bad.code != 0);
  CHECK_THAT(bad.err, Catch::Contains("--euler does not apply to --op translate"));
  CHECK(!fs::exists(d / "x.obj"));

  // The edit file: "frame": "playcanvas" turns its boxes and ops the same way.
  Rng rng(3);
  Gaussians scene = test::random_gaussians(200, 3, rng);
  scene.means *= 0.3f;
  write_gaussians(d / "s.ply", scene);
  auto vec = [](double a, double b, double c) { return nlohmann::json::array({a, b, c}); };
  const nlohmann::json edit = {
      {"splatdeform_edit", 1},
      {"scene", "s.ply"},
      {"frame", "playcanvas"},
      {"edits",
       {{{"inner", {{"box", {vec(-2, -2, -2), vec(2, 2, 2)}}}},
         {"outer", {{"box", {vec(-6, -6, -6), vec(6, 6, 6)}}}},
         {"target",
          {{"ops", {{{"op", "rotate"}, {"euler", vec(rx, ry, rz)}, {"center", vec(0, 0, 0)}}, {{"op", "translate"}, {"by", vec(0.1, 0.2, 0.3)}}}}}},
         {"mode", "discrete"}}}}};
  write_file_atomic(d / "pc.json", edit.dump());
  const Run e = run("splatdeform --edit " + (d / "pc.json").string() + " -o " + (d / "pc.ply").string() + " --quiet", d.path());
  INFO(e.err);
  REQUIRE(e.code == 0);
  const Gaussians moved = read_gaussians(d / "pc.ply");
  for (Eigen::Index i = 0; i < scene.size(); ++i) {
    const Eigen::Vector3d x = scene.means.row(i).cast<double>().transpose();
    CHECK((moved.means.row(i).cast<double>().transpose() - (R * x + Eigen::Vector3d(-0.1, -0.2, 0.3))).norm() < 1e-5);
  }
  // And against splat-transform itself, SH included, when it is installed.
  const fs::path st = fs::path(SD_SOURCE_DIR) / ".node-tools" / "node_modules" / ".bin" / "splat-transform";
  if (!fs::exists(st)) {
    WARN("skipped the splat-transform comparison: not installed (scripts/install-deps.sh --with-node-tools)");
    return;
  }
  const std::string cmd = st.string() + " -q -w " + (d / "s.ply").string() + " -r 10,25,-40 -t 0.1,0.2,0.3 " + (d / "st.ply").string() +
                          " > " + (d / "st.log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  INFO(test::read_bytes(d / "st.log"));
  REQUIRE(rc == 0);
  const Gaussians theirs = read_gaussians(d / "st.ply");
  REQUIRE(theirs.size() == moved.size());
  REQUIRE(theirs.sh_degree == 3);
  double dp = 0, dq = 0, dsh = 0;
  for (Eigen::Index i = 0; i < theirs.size(); ++i) {
    dp = std::max<double>(dp, (theirs.means.row(i) - moved.means.row(i)).cwiseAbs().maxCoeff());
    const double dot = std::abs(theirs.rotations.row(i).normalized().dot(moved.rotations.row(i).normalized()));
    dq = std::max(dq, 1.0 - dot);
    dsh = std::max<double>(dsh, (theirs.sh.row(i) - moved.sh.row(i)).cwiseAbs().maxCoeff());
  }
  CHECK(dp < 1e-5);
  CHECK(dq < 1e-6);
  CHECK(dsh < 1e-4);
}

TEST_CASE("cageedit rotates, scales and bends exactly what the region selects", "[tools][deform]") {
  test::TempDir d;
  const Mesh cage = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 1.0; }, Eigen::Vector3d::Constant(-1.3),
                                  Eigen::Vector3d::Constant(1.3), 0.4);
  write_mesh(d / "c.obj", cage);
  const std::string c = (d / "c.obj").string();
  REQUIRE(run("cageedit " + c + " --op rotate --axis z --angle 90 --center 0,0,0 -o " + (d / "r.obj").string() + " --quiet", d.path()).code == 0);
  const Mesh r = read_mesh(d / "r.obj");
  REQUIRE(r.V.rows() == cage.V.rows());
  CHECK(r.F == cage.F);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    CHECK(r.V(i, 0) == Approx(-cage.V(i, 1)).margin(1e-5));
    CHECK(r.V(i, 1) == Approx(cage.V(i, 0)).margin(1e-5));
    CHECK(r.V(i, 2) == Approx(cage.V(i, 2)).margin(1e-5));
  }
  REQUIRE(run("cageedit " + c + " --op scale --factor 2,1,1 --region indices:0,3 --center 0,0,0 -o " + (d / "s.obj").string() + " --quiet",
              d.path())
              .code == 0);
  const Mesh s = read_mesh(d / "s.obj");
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    const double f = (i == 0 || i == 3) ? 2.0 : 1.0;
    CHECK(s.V(i, 0) == Approx(f * cage.V(i, 0)).margin(1e-5));
    CHECK(s.V(i, 1) == Approx(cage.V(i, 1)).margin(1e-5));
  }
  // Bend of the upper half about x: no change at the pivot plane, the full angle at the top,
  // distances to the centre kept.
  REQUIRE(run("cageedit " + c + " --op bend --region plane:0,1,0,0 --axis x --along y --center 0,0,0 --angle 40 -o " +
                  (d / "b.obj").string() + " --quiet",
              d.path())
              .code == 0);
  const Mesh b = read_mesh(d / "b.obj");
  const double top = cage.V.col(1).maxCoeff();
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    CHECK(b.V.row(i).norm() == Approx(cage.V.row(i).norm()).margin(1e-5));
    CHECK(b.V(i, 0) == Approx(cage.V(i, 0)).margin(1e-5));
    if (cage.V(i, 1) < 0) CHECK((b.V.row(i) - cage.V.row(i)).norm() < 1e-5);
    if (cage.V(i, 1) == top) {
      const double a = std::atan2(b.V(i, 2), b.V(i, 1)) - std::atan2(cage.V(i, 2), cage.V(i, 1));
      CHECK(a * 180 / M_PI == Approx(40).margin(1e-3));
    }
  }
}

TEST_CASE("nerftrain on a user's dataset: off the origin, no sd_box, one file split by --holdout", "[tools][radiance][bounds]") {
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
              " --steps 5 --batch-rays 64 --levels 2 --log2-table 10 --occupancy 16 --holdout every:4 --report " + report + " --quiet",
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
              " --steps 2 --batch-rays 64 --levels 2 --log2-table 10 --occupancy 16 --box-from data --report " + report + " --quiet",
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
  Run r = run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 12 --val 2 --test 3 --size 24 --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* f : {"transforms_train.json", "transforms_val.json", "transforms_test.json", "train/r_11.png", "test/r_2.png"})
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
  r = run("nerftrain " + data + "/transforms_train.json -o " + model + " --steps 40 --batch-rays 256 --levels 4 --log2-table 12 --march-steps 64 --val " +
              data + "/transforms_val.json --report " + (d / "train.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto tr = nlohmann::json::parse(test::read_bytes(d / "train.json"));
  CHECK(tr["steps"] == 40);
  CHECK(tr["rays_per_second"].get<double>() > 0);
  // Measured: 17.0 dB after 40 steps (deterministic for the seed and thread count).
  CHECK(tr["val_psnr_white"].get<double>() > 15);
  r = run("nerfrender " + model + " --cameras " + data + "/transforms_test.json --out " + (d / "pred").string() + " --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* f : {"r_0.png", "r_1.png", "r_2.png"}) CHECK(fs::exists(d / "pred" / f));
  r = run("nerfeval --pred " + (d / "pred").string() + " --gt " + data + "/transforms_test.json --report " + (d / "eval.json").string(), d.path());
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
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "w.ngp").string() + " --steps 5 --batch-rays 64 --levels 2 --log2-table 10 " +
              "--background white --occupancy 16 --report " + (d / "w.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "w.json"))["background"] == "white");
  // nerfeval scores splat renders too: splatrender from the test transforms, over white, gives
  // back the dataset's views (made by the same rasterizer) almost exactly.
  r = run("splatrender " + (d / "limb.ply").string() + " --cameras " + data + "/transforms_test.json --background white --out " +
              (d / "splat").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  r = run("nerfeval --pred " + (d / "splat").string() + " --gt " + data + "/transforms_test.json --report " + (d / "se.json").string(), d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "se.json"))["psnr"].get<double>() > 38);
  // One-line errors: a damaged checkpoint, a missing rendered view.
  write_file_atomic(d / "bad.ngp", "SDNGPFLD and then nothing useful at all, not even a full header of sixty bytes or more");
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

namespace {
// An axis-aligned box [lo, hi], 8 vertices and 12 outward triangles, appended to `m`.
void add_box(Mesh& m, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Index base = m.V.rows();
  m.V.conservativeResize(base + 8, 3);
  for (int k = 0; k < 8; ++k)
    m.V.row(base + k) << (k & 1 ? hi.x() : lo.x()), (k & 2 ? hi.y() : lo.y()), (k & 4 ? hi.z() : lo.z());
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  const Eigen::Index fb = m.F.rows();
  m.F.conservativeResize(fb + 12, 3);
  for (int k = 0; k < 12; ++k) m.F.row(fb + k) << static_cast<int>(base + f[k][0]), static_cast<int>(base + f[k][1]), static_cast<int>(base + f[k][2]);
}
}  // namespace

TEST_CASE("splatdeform refuses a rest cage that intersects itself and reports a target that does", "[tools][deform][errors]") {
  test::TempDir d;
  test::RandomSceneOptions so;
  so.count = 200;
  write_gaussians(d / "s.ply", test::random_scene(so));
  // Two overlapping boxes as one cage: closed, manifold and outward, but not a simple surface.
  Mesh two;
  add_box(two, Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1));
  add_box(two, Eigen::Vector3d(0, -0.5, -0.5), Eigen::Vector3d(2, 0.5, 0.5));
  REQUIRE(check_mesh(two).is_closed_outward_manifold());
  write_mesh(d / "two.obj", two);
  Run r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "two.obj").string() + " --target " + (d / "two.obj").string() +
                  " -o " + (d / "o.ply").string() + " --quiet",
              d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("two.obj: the cage intersects itself (faces") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "o.ply"));
  // One box, and as the target the same box with a corner pushed through the opposite side.
  Mesh box;
  add_box(box, Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1));
  Mesh pierced = box;
  pierced.V.row(7) << -1.5, -1.5, -1.5;
  write_mesh(d / "box.obj", box);
  write_mesh(d / "pierced.obj", pierced);
  r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "box.obj").string() + " --target " + (d / "pierced.obj").string() +
              " -o " + (d / "o.ply").string() + " --report " + (d / "r.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.find("pierced.obj intersects itself") != std::string::npos);
  const auto j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  REQUIRE(j["target_self_intersection"].is_array());
  CHECK(j["target_self_intersection"].size() == 2);
  r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "box.obj").string() + " --target " + (d / "box.obj").string() +
              " -o " + (d / "o2.ply").string() + " --report " + (d / "r2.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "r2.json"))["target_self_intersection"].is_null());
}

TEST_CASE("running out of memory and bad recipe values are one line saying what and where", "[tools][errors]") {
  test::TempDir d;
  test::RandomSceneOptions so;
  so.count = 200;
  write_gaussians(d / "s.ply", test::random_scene(so));
#if !defined(__SANITIZE_ADDRESS__)
  // Under an address-space limit of 1.5 GB the 12000² frame (about 9 GiB by the check's 64 bytes
  // per pixel, which the machine's free memory allows) cannot be allocated: the message says what
  // was being done and how much was asked for. (Not under AddressSanitizer, which needs the
  // address space for its shadow memory.)
  const std::string cmd = "ulimit -v 1500000; " + std::string(SD_TOOLS_DIR) + "/splatrender " + (d / "s.ply").string() +
                          " --orbit 1 --width 12000 --height 12000 --out " + (d / "r").string() + " --quiet 2> " + (d / "err.txt").string();
  const int status = std::system(cmd.c_str());
  const std::string err = test::read_bytes(d / "err.txt");
  INFO(err);
  if (tools::available_memory_bytes() > 12000.0 * 12000.0 * 64) {
    CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 1));
    CHECK(std::count(err.begin(), err.end(), '\n') == 1);
    CHECK(err.find("splatrender: error: out of memory while rendering orbit_000 (12000x12000) (a ") != std::string::npos);
    CHECK(err.find(" allocation failed)") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "r" / "orbit_000.png"));
  }
#endif
  // A recipe value of the wrong type: the message names the recipe and the value's JSON path.
  std::string recipe = test::read_bytes(fs::path(SD_SOURCE_DIR) / "scenes/creature.json");
  const std::string radius = "\"ra\": 0.16";
  REQUIRE(recipe.find(radius) != std::string::npos);
  recipe.replace(recipe.find(radius), radius.size(), "\"ra\": \"wide\"");
  test::write_text(d / "recipe.json", recipe);
  const Run r = run("makescene " + (d / "recipe.json").string() + " --gaussians 500 -o " + (d / "m.ply").string() + " --quiet", d.path());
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
  const Run p = run("splatsheet " + (d / "cut.png").string() + " " + (d / "a.png").string() + " -o " + (d / "sheet.png").string(), d.path());
  INFO(p.err);
  CHECK(p.code == 1);
  CHECK(std::count(p.err.begin(), p.err.end(), '\n') == 1);
  CHECK(p.err.rfind("splatsheet: error: " + (d / "cut.png").string() + ": ", 0) == 0);
  CHECK(p.err.find("libpng") == std::string::npos);
  CHECK_FALSE(fs::exists(d / "sheet.png"));
}

TEST_CASE("nerfedit: an edit file on a trained field gives before/after renders and a report; an identity edit changes nothing", "[tools][radiance][edit]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r = run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 12 --val 1 --test 1 --size 24 --quiet", d.path());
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
                          {"edits", {{{"inner", {{"box", {vec(c - 0.5 * h), vec(c + 0.5 * h)}}}},
                                      {"outer", {{"box", {vec(c - 1.5 * h), vec(c + 1.5 * h)}}}},
                                      {"target", {{"ops", ops}}},
                                      {"mode", "discrete"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "move.json", edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d(0.6 * h.x(), 0, 0))}}}).dump());
  write_file_atomic(d / "same.json", edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d::Zero())}}}).dump());
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "out").string() + " --report " + (d / "r.json").string() +
              " --html " + (d / "page.html").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  {  // the before/after page: both views under sliders, the figures, no 3D view (a field)
    const std::string page = test::read_bytes(d / "page.html");
    std::size_t sliders = 0;
    for (std::size_t at = page.find("class=\"sd-compare\""); at != std::string::npos; at = page.find("class=\"sd-compare\"", at + 1)) ++sliders;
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
  r = run("nerfedit " + (d / "move.json").string() + " --warp exact -o " + (d / "exact").string() + " --report " + (d / "x.json").string() + " --quiet", d.path());
  REQUIRE(r.code == 0);
  const auto xrep = nlohmann::json::parse(test::read_bytes(d / "x.json"));
  CHECK(xrep["edits"][0]["warp"]["samples_exact"] == xrep["edits"][0]["warp"]["samples_in_reach"]);
  for (std::size_t v = 0; v < 2; ++v) {
    const double a = rep["views"][v]["mean_abs_change"].get<double>(), b = xrep["views"][v]["mean_abs_change"].get<double>();
    CHECK(std::abs(a - b) <= 0.02 * b);
  }
  r = run("nerfedit " + (d / "same.json").string() + " -o " + (d / "same").string() + " --report " + (d / "s.json").string() + " --quiet", d.path());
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
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0000.png")) == test::read_bytes(v["before"].get<std::string>()));
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0002.png")) == test::read_bytes(v["after"].get<std::string>()));
    CHECK(test::read_bytes(d / "anim" / "frames" / (name + "_0001.png")) != test::read_bytes(v["after"].get<std::string>()));
  }
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "shard").string() + " --frames 3 --frame-range 1:2 --quiet", d.path());
  REQUIRE(r.code == 0);
  CHECK(!fs::exists(d / "shard" / "before"));  // a shard renders only its frames
  CHECK(!fs::exists(d / "shard" / "frames" / "orbit_000_0000.png"));
  CHECK(test::read_bytes(d / "shard" / "frames" / "orbit_000_0001.png") == test::read_bytes(d / "anim" / "frames" / "orbit_000_0001.png"));
  for (int task = 0; task < 2; ++task) {
    const std::string cmd = "cd " + d.path().string() + " && SLURM_ARRAY_TASK_ID=" + std::to_string(task) +
                            " SLURM_ARRAY_TASK_COUNT=2 EDIT=move.json FRAMES=3 OUT=slurm BIN=" + SD_TOOLS_DIR + " bash " + SD_SOURCE_DIR +
                            "/scripts/slurm_frames.sh > slurm.log 2>&1";
    INFO(cmd << "\n" << test::read_bytes(d / "slurm.log"));
    REQUIRE(std::system(cmd.c_str()) == 0);
  }
  for (int k = 0; k < 3; ++k)
    for (const char* view : {"orbit_000", "orbit_001"}) {
      const std::string f = std::string(view) + "_000" + std::to_string(k) + ".png";
      CHECK(test::read_bytes(d / "slurm" / "frames" / f) == test::read_bytes(d / "anim" / "frames" / f));
    }
  CHECK(fs::exists(d / "slurm" / "report_0.json"));
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "o4").string() + " --frames 3 --frame-range 2:5", d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("--frame-range 2:5: the animation has 3 frames"));
  // A splat scene is not a field; an output over the edit file is refused; nothing written.
  nlohmann::json splat = edit({{{"op", "translate"}, {"by", vec(Eigen::Vector3d::Zero())}}});
  splat["scene"] = "limb.ply";
  write_file_atomic(d / "splat.json", splat.dump());
  r = run("nerfedit " + (d / "splat.json").string() + " -o " + (d / "o2").string(), d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("limb.ply is not a radiance-field checkpoint"));
  r = run("nerfedit " + (d / "move.json").string() + " -o " + (d / "o3").string() + " --report " + (d / "move.json").string(), d.path());
  CHECK(r.code == 1);
  CHECK(!fs::exists(d / "o2"));
  CHECK(!fs::exists(d / "o3"));
}

TEST_CASE("splatdeform --edit: the edit file's forward map on a splat scene; an identity edit changes nothing", "[tools][edit]") {
  test::TempDir d;
  const Gaussians g = limb_scene();
  write_gaussians(d / "limb.ply", g);
  const Eigen::Vector3d lo = g.means.colwise().minCoeff().cast<double>().transpose(), hi = g.means.colwise().maxCoeff().cast<double>().transpose();
  const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo) + Eigen::Vector3d::Constant(1e-3);
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  const Eigen::Vector3d ilo = c - 0.4 * h, ihi = c + 0.4 * h, by(0.3 * h.x(), 0, 0);
  auto edit = [&](const Eigen::Vector3d& move) {
    return nlohmann::json{{"splatdeform_edit", 1},
                          {"scene", "limb.ply"},
                          {"edits", {{{"inner", {{"box", {vec(ilo), vec(ihi)}}}},
                                      {"outer", {{"box", {vec(c - 2.0 * h), vec(c + 2.0 * h)}}}},
                                      {"target", {{"ops", {{{"op", "translate"}, {"by", vec(move)}}}}}},
                                      {"mode", "discrete"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "move.json", edit(by).dump());
  write_file_atomic(d / "same.json", edit(Eigen::Vector3d::Zero()).dump());
  Run r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "moved.ply").string() + " --render-dir " + (d / "rd").string() +
                  " --report " + (d / "r.json").string() + " --quiet",
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Gaussians m = read_gaussians(d / "moved.ply");
  REQUIRE(m.size() == g.size());
  int inside = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d x = g.means.row(i).cast<double>().transpose();
    if ((x.array() > ilo.array()).all() && (x.array() < ihi.array()).all()) {
      ++inside;
      CHECK((m.means.row(i).cast<double>().transpose() - (x + by)).norm() < 1e-5);  // the part moved by `by`
    } else {
      CHECK(m.means.row(i) == g.means.row(i));  // discrete: the rest stays, to the bit
    }
  }
  CHECK(inside > 10);
  CHECK(fs::exists(d / "rd" / "sheet_orbit_000.png"));
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["moved"].get<int>() == inside);
  r = run("splatdeform --edit " + (d / "same.json").string() + " -o " + (d / "same.ply").string() + " --quiet", d.path());
  REQUIRE(r.code == 0);
  CHECK(test::read_bytes(d / "same.ply") == test::read_bytes(d / "limb.ply"));
  // An inner cage built around the scene's Gaussians in a region ({"auto": …}) moves them.
  {
    nlohmann::json au = edit(by);
    char region[160];
    std::snprintf(region, sizeof region, "box:%g,%g,%g,%g,%g,%g", ilo.x(), ilo.y(), ilo.z(), ihi.x(), ihi.y(), ihi.z());
    au["edits"][0]["inner"] = {{"auto", {{"region", region}, {"vertices", 24}}}};
    au["edits"][0]["outer"] = {{"offset", 0.5}};
    write_file_atomic(d / "auto.json", au.dump());
    r = run("splatdeform --edit " + (d / "auto.json").string() + " -o " + (d / "auto.ply").string() + " --report " + (d / "a.json").string() +
                " --quiet",
            d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const auto arep = nlohmann::json::parse(test::read_bytes(d / "a.json"));
    CHECK(arep["moved"].get<int>() >= inside);  // everything in the region, and what the cage's margin takes along
  }
  // An animation: frame 0 renders the rest scene, the last the full edit, to the bit; a shard
  // renders its frames alone; frames without --render-dir are refused.
  r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "m2.ply").string() + " --render-dir " + (d / "an").string() +
              " --frames 4 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  for (const char* view : {"orbit_000", "orbit_001"}) {
    const std::string v = view;
    CHECK(test::read_bytes(d / "an" / "frames" / (v + "_0000.png")) == test::read_bytes(d / "an" / "before" / (v + ".png")));
    CHECK(test::read_bytes(d / "an" / "frames" / (v + "_0003.png")) == test::read_bytes(d / "an" / "after" / (v + ".png")));
  }
  r = run("splatdeform --edit " + (d / "move.json").string() + " --render-dir " + (d / "sh").string() + " --frames 4 --frame-range 1:3 --quiet", d.path());
  REQUIRE(r.code == 0);
  CHECK(!fs::exists(d / "sh" / "after"));
  CHECK(!fs::exists(d / "sh" / "frames" / "orbit_000_0003.png"));
  CHECK(test::read_bytes(d / "sh" / "frames" / "orbit_001_0002.png") == test::read_bytes(d / "an" / "frames" / "orbit_001_0002.png"));
  r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "m3.ply").string() + " --frames 4", d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("needs --render-dir"));
  // A field checkpoint is not a splat scene; --edit with --cage is a usage error.
  nlohmann::json field = edit(by);
  field["scene"] = "m.ngp";
  write_file_atomic(d / "field.json", field.dump());
  r = run("splatdeform --edit " + (d / "field.json").string() + " -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("m.ngp is not a splat scene"));
  r = run("splatdeform --edit " + (d / "move.json").string() + " --cage " + (d / "limb.ply").string() + " -o " + (d / "y.ply").string(), d.path());
  CHECK(r.code == 2);
  CHECK(!fs::exists(d / "x.ply"));
  CHECK(!fs::exists(d / "y.ply"));
}

TEST_CASE("nested-cage edits: one edit file on the bundled splat scene and on a field trained on its renders agrees from held-out views", "[tools][edit][slow]") {
  // Issue 13's consistency claim: PSNR(edited field, edited splats) ≥ PSNR(unedited field,
  // unedited splats) − 1.5 dB. The edits: the tail lift of scenes/edits, and the head and neck
  // turned 30° about the vertical inside the head tilt's cages (the 30° tilt itself shows the head
  // from below the data's −10° views and loses 2.2 dB: see the README).
  test::TempDir d;
  const std::string src = SD_SOURCE_DIR;
  Run r = run("makescene " + src + "/scenes/creature.json -o " + (d / "creature.ply").string() + " --quiet", d.path());
  REQUIRE(r.code == 0);
  r = run("nerfdata --recipe " + src + "/scenes/creature_nerf.json " + (d / "creature.ply").string() + " -o " + (d / "data").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  r = run("nerftrain " + (d / "data" / "transforms_train.json").string() + " -o " + (d / "f.ngp").string() +
              " --steps 1500 --box=-2,-0.5,-1.2,2,3.2,1.2 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  nlohmann::json e = nlohmann::json::parse(test::read_bytes(fs::path(src) / "scenes" / "edits" / "creature_head_tilt.json"));
  e["scene"] = "f.ngp";
  e["edits"][0]["target"]["ops"][0]["axis"] = {0, 1, 0};
  write_file_atomic(d / "turn.json", e.dump());
  // And the issue's own example, the continuous tail lift with its inner cage built around the tail.
  nlohmann::json tail = nlohmann::json::parse(test::read_bytes(fs::path(src) / "scenes" / "edits" / "creature_tail_lift.json"));
  tail["scene"] = "f.ngp";
  write_file_atomic(d / "tail.json", tail.dump());
  r = run("editbench " + (d / "turn.json").string() + " " + (d / "tail.json").string() + " --splats " + (d / "creature.ply").string() + " --cameras " +
              (d / "data" / "transforms_test.json").string() + " --consistency-only --report " + (d / "r.json").string(),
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

TEST_CASE("cagefit fits a cage to masks of a moved scene, and to one sketch; its errors", "[tools][fit]") {
  test::TempDir d;
  // A small scene in front of three cameras, its box cage, and masks of the scene deformed by the
  // box moved (a translation): what cagefit should give back.
  test::RandomSceneOptions so;
  so.count = 120, so.sh_degree = 0, so.spread = 0.08, so.depth_lo = 3.6, so.depth_hi = 4.4;
  so.log_scale_mean = -1.9, so.log_scale_sd = 0.2, so.seed = 9;
  Gaussians g = test::random_scene(so);
  g.opacity_logits.setConstant(4.0f);  // opaque, as a trained object's Gaussians: alpha near 1 inside its outline
  write_gaussians(d / "scene.ply", g);
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  write_mesh(d / "cage.obj", cage);
  Mesh truth = cage;
  truth.V.rowwise() += Eigen::RowVector3d(0.06, -0.04, 0.05);
  Gaussians moved = g;
  CageDeformer def(cage);
  def.bind(moved);
  def.deform(truth, moved);
  std::vector<Camera> cams;
  fs::create_directories(d / "masks");
  int k = 0;
  for (double deg : {0.0, 40.0, -50.0}) {
    Camera c = test::front_camera(160, 144, 240);  // masks at 4× the fit's 40-pixel views
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    c.set_pose(Eigen::Vector3d(0, 0, 4) - R * Eigen::Vector3d(0, 0, 4), R);
    c.name = "view" + std::to_string(k++);
    const RenderResult r = render(moved, c);
    Image m(c.width, c.height, 1);
    for (std::size_t p = 0; p < r.alpha.size(); ++p) m.data[p] = r.alpha[p] >= 0.5f ? 1.0f : 0.0f;
    write_image(d / "masks" / (c.name + ".png"), m);
    cams.push_back(c);
  }
  write_cameras_json(d / "cameras.json", cams);
  const std::string base = (d / "scene.ply").string() + " --cage " + (d / "cage.obj").string() + " --cameras " + (d / "cameras.json").string();
  const test::ToolRun fit = run("cagefit " + base + " --masks " + (d / "masks").string() + " --resolution 40 -o " + (d / "fit.obj").string() +
                              " --deformed " + (d / "fit.ply").string() + " --report " + (d / "fit.json").string() +
                              " --render-dir " + (d / "sheets").string(),
                          d.path());
  INFO(fit.err);
  REQUIRE(fit.code == 0);
  CHECK_THAT(fit.err, Catch::Contains("cagefit: level 1/1 (40 px), round 4/4, iteration 1,"));
  const Mesh fitted = read_mesh(d / "fit.obj");
  REQUIRE(fitted.V.rows() == cage.V.rows());
  CHECK(fitted.F == cage.F);
  // The scene is what the masks see (the cage's far corners are free to wander a little): the
  // fitted scene's centres against the moved ones, RMS, beside the rest scene's.
  const Gaussians fitted_scene = read_gaussians(d / "fit.ply");
  REQUIRE(fitted_scene.size() == g.size());
  auto rms = [&](const Gaussians& a) {
    return std::sqrt((a.means - moved.means).cast<double>().rowwise().squaredNorm().mean());
  };
  INFO("centres RMS to the truth: fitted " << rms(fitted_scene) << ", rest " << rms(g));
  CHECK(rms(fitted_scene) < 0.2 * rms(g));  // (0.013 against 0.088 here: a fifth of a fit pixel)
  const nlohmann::json rep = nlohmann::json::parse(test::read_bytes(d / "fit.json"));
  CHECK(rep["mean_iou_after"].get<double>() > rep["mean_iou_before"].get<double>());
  CHECK(rep["mean_iou_after"].get<double>() >= 0.97);
  CHECK(rep["views"].size() == 3);
  CHECK(rep["det_j_min"].get<double>() > 0.2);  // no fold, no flattening for a translation
  CHECK(rep["levels"].size() == 4);             // one level (the object is small), four rounds
  CHECK(rep["levels"][0]["rim_points"].get<int>() > 0);
  // Sheets: rest | mask | fitted per view, at least 256 pixels tall, three panels wide.
  REQUIRE(rep["sheets"].size() == 3);
  for (int v = 0; v < 3; ++v) {
    const Image sheet = read_image(d / "sheets" / ("sheet_view" + std::to_string(v) + ".png"));
    CHECK(sheet.height >= 256);
    CHECK(sheet.width >= 3 * 256);
  }
  // One sketch: the front view's mask alone.
  REQUIRE(run("cagefit " + base + " --sketch " + (d / "masks" / "view0.png").string() + " --view view0 --resolution 40 -o " +
                  (d / "sketch.obj").string() + " --quiet --report " + (d / "sketch.json").string(),
              d.path())
              .code == 0);
  const nlohmann::json sk = nlohmann::json::parse(test::read_bytes(d / "sketch.json"));
  CHECK(sk["mode"] == "sketch");
  CHECK(sk["views"][0]["iou_after"].get<double>() >= 0.97);
  {  // The same through a nested-cage edit file: the cage as its inner cage, a larger outer box,
     // the fit's start an identity edit; the fitted edit file's scene is the truth's.
    auto vec = [](double x, double y, double z) { return nlohmann::json::array({x, y, z}); };
    const nlohmann::json e = {{"splatdeform_edit", 1},
                              {"scene", "scene.ply"},
                              {"edits", {{{"inner", "cage.obj"},
                                          {"outer", {{"box", {vec(-2, -2, 2), vec(2, 2, 6)}}}},
                                          {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, 0, 0)}}}}}},
                                          {"mode", "discrete"}}}}};
    write_file_atomic(d / "edit.json", e.dump());
    const test::ToolRun ef = run("cagefit " + (d / "scene.ply").string() + " --edit " + (d / "edit.json").string() + " --cameras " +
                                     (d / "cameras.json").string() + " --masks " + (d / "masks").string() + " --resolution 40 -o " +
                                     (d / "fitted_edit.json").string() + " --deformed " + (d / "fit_edit.ply").string() +
                                     " --report " + (d / "edit_rep.json").string() + " --quiet",
                                 d.path());
    INFO(ef.err);
    REQUIRE(ef.code == 0);
    const Gaussians via_edit = read_gaussians(d / "fit_edit.ply");
    INFO("centres RMS to the truth through the edit: " << rms(via_edit));
    CHECK(rms(via_edit) < 0.2 * rms(g));
    const nlohmann::json er = nlohmann::json::parse(test::read_bytes(d / "edit_rep.json"));
    CHECK(er["scene_kind"] == "splats");
    CHECK(er["mean_iou_after"].get<double>() >= 0.97);
    // The fitted edit file names the scene and its cages relative to itself, and splatdeform
    // applies it: the same scene as --deformed wrote.
    const nlohmann::json fe = nlohmann::json::parse(test::read_bytes(d / "fitted_edit.json"));
    CHECK(fe["scene"] == "scene.ply");
    CHECK(fe["edits"][0]["target"] == "fitted_edit.edit0.target.obj");
    CHECK(fe["edits"][0]["mode"] == "discrete");
    const test::ToolRun sd = run("splatdeform " + (d / "scene.ply").string() + " --edit " + (d / "fitted_edit.json").string() + " -o " +
                                     (d / "applied.ply").string() + " --quiet",
                                 d.path());
    INFO(sd.err);
    REQUIRE(sd.code == 0);
    CHECK((read_gaussians(d / "applied.ply").means - via_edit.means).cwiseAbs().maxCoeff() < 1e-5f);
  }
  // Errors, one line each, nothing written.
  auto fails = [&](const std::string& args, const std::string& says) {
    const test::ToolRun r = run("cagefit " + base + " " + args + " -o " + (d / "bad.obj").string(), d.path());
    INFO(args << " -> " << r.err);
    CHECK(r.code != 0);
    CHECK_THAT(r.err, Catch::Contains(says));
    CHECK(!fs::exists(d / "bad.obj"));
  };
  fails("", "give either --masks DIR or --sketch FILE --view NAME");
  fails("--masks " + (d / "masks").string() + " --sketch " + (d / "masks" / "view0.png").string() + " --view view0", "give either");
  fails("--sketch " + (d / "masks" / "view0.png").string(), "--sketch needs --view");
  fails("--sketch " + (d / "masks" / "view0.png").string() + " --view nope", "--view nope: no such camera");
  fs::create_directories(d / "few");
  fs::copy_file(d / "masks" / "view0.png", d / "few" / "view0.png");
  fails("--masks " + (d / "few").string(), "no mask for camera 'view1'");
  {  // an unreadable mask: named, nothing written
    fs::create_directories(d / "broken");
    for (const char* n : {"view0.png", "view1.png"}) fs::copy_file(d / "masks" / n, d / "broken" / n);
    std::FILE* f = std::fopen((d / "broken" / "view2.png").string().c_str(), "wb");
    std::fputs("not a png", f);
    std::fclose(f);
    fails("--masks " + (d / "broken").string(), "view2.png");
  }
  write_image(d / "empty.png", Image(160, 144, 1, 0.0f));
  fails("--sketch " + (d / "empty.png").string() + " --view view0", "mask of camera 'view0': empty");
  write_image(d / "full.png", Image(160, 144, 1, 1.0f));
  fails("--sketch " + (d / "full.png").string() + " --view view0", "mask of camera 'view0': full");
  fails("--masks " + (d / "masks").string() + " --fixed box:9,9,9,10,10,10x", "box");
  fails("--masks " + (d / "masks").string() + " --huber 0.1 --cauchy 0.1", "excludes");
  {  // an output onto an input (a mask) is refused before any work, the mask left as it was
    const std::string before = test::read_bytes(d / "masks" / "view2.png");
    const test::ToolRun r = run("cagefit " + base + " --masks " + (d / "masks").string() + " -o " + (d / "masks" / "view2.png").string(), d.path());
    CHECK(r.code != 0);
    CHECK_THAT(r.err, Catch::Contains("view2.png"));
    CHECK(test::read_bytes(d / "masks" / "view2.png") == before);
  }
  // splatrender --format mask writes the same masks from the same cameras.
  REQUIRE(run("splatrender " + (d / "scene.ply").string() + " --cameras " + (d / "cameras.json").string() + " --format mask --out " +
                  (d / "own").string() + " --quiet",
              d.path())
              .code == 0);
  const Image own = read_image(d / "own" / "view1.png");
  const RenderResult r1 = render(g, cams[1]);
  REQUIRE(own.width == cams[1].width);
  int differ = 0, inside = 0, grey = 0;
  for (std::size_t p = 0; p < r1.alpha.size(); ++p) {
    const float v = own.data[p * static_cast<std::size_t>(own.channels)];
    inside += v > 0.5f;
    differ += (v > 0.5f) != (r1.alpha[p] >= 0.5f);
    grey += v != 0.0f && v != 1.0f;
  }
  CHECK(differ == 0);
  CHECK(grey == 0);
  CHECK(inside > 500);
}

TEST_CASE("cagefit --edit fits the inner cage of an edit to masks of a radiance field; its errors", "[tools][fit][radiance]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r = run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 16 --val 1 --test 4 --size 32 --quiet", d.path());
  REQUIRE(r.code == 0);
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "m.ngp").string() +
              " --steps 300 --batch-rays 512 --levels 6 --log2-table 14 --march-steps 96 --box=-1.3,-0.6,-0.6,1.3,0.6,0.6 --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  // The limb (a rod along x, radius 0.18) with its right end lifted: the inner box holds x > 0.35,
  // the outer box the whole limb and room around it, inside the field's scene box (content moved
  // out of it would not be drawn). The truth moves the end up by 0.12; the fit starts from an
  // identity edit (translate by 0).
  auto vec = [](double x, double y, double z) { return nlohmann::json::array({x, y, z}); };
  auto edit = [&](double lift) {
    return nlohmann::json{{"splatdeform_edit", 1},
                          {"scene", "m.ngp"},
                          {"edits", {{{"name", "lift the end"},
                                      {"inner", {{"box", {vec(0.35, -0.3, -0.3), vec(1.15, 0.3, 0.3)}}}},
                                      {"outer", {{"box", {vec(-1.25, -0.55, -0.55), vec(1.25, 0.55, 0.55)}}}},
                                      {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, lift, 0)}}}}}},
                                      {"mode", "continuous"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "truth.json", edit(0.12).dump());
  write_file_atomic(d / "start.json", edit(0).dump());
  // Masks of the edited field (its own renders through the warp) from the four test views at 64 px.
  std::vector<Camera> cams = read_camera_file(fs::path(data) / "transforms_test.json");
  for (Camera& c : cams) {
    const double s = 64.0 / c.width;
    c.width = 64, c.height = 64, c.fx *= s, c.fy *= s, c.cx *= s, c.cy *= s;
  }
  write_cameras_json(d / "cameras.json", cams);
  const NerfModel model = NerfModel::load(d / "m.ngp");
  const Mesh inner = box_mesh(Eigen::Vector3d(0.35, -0.3, -0.3), Eigen::Vector3d(1.15, 0.3, 0.3));
  const Mesh outer = box_mesh(Eigen::Vector3d(-1.25, -0.55, -0.55), Eigen::Vector3d(1.25, 0.55, 0.55));
  Eigen::MatrixX3d truth = inner.V;
  truth.col(1).array() += 0.12;
  std::vector<NestedCageMap> maps;
  maps.emplace_back(inner, truth, outer);
  const FieldWarp warp(std::move(maps));
  const OccupancyGrid occ = edited_occupancy(model, warp);
  fs::create_directories(d / "masks");
  const std::vector<std::string> names = tools::unique_frame_names(cams);
  double moved_pixels = 0;
  for (std::size_t v = 0; v < cams.size(); ++v) {
    const NerfModel::Render edited = model.render(cams[v], {0, 0, 0}, 0, &warp, &occ), rest = model.render(cams[v], {0, 0, 0});
    Image m(cams[v].width, cams[v].height, 1);
    for (std::size_t p = 0; p < edited.alpha.size(); ++p) {
      m.data[p] = edited.alpha[p] >= 0.5f ? 1.0f : 0.0f;
      moved_pixels += (edited.alpha[p] >= 0.5f) != (rest.alpha[p] >= 0.5f);
    }
    write_image(d / "masks" / (names[v] + ".png"), m);
  }
  REQUIRE(moved_pixels > 20);  // the edit shows in the masks
  // nerfrender --format mask writes the rest field's own masks (to paint over): α ≥ ½, as here.
  r = run("nerfrender " + (d / "m.ngp").string() + " --cameras " + (d / "cameras.json").string() + " --format mask --out " +
              (d / "rest_masks").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  {
    const Image own = read_image(d / "rest_masks" / (names[1] + ".png"));
    const NerfModel::Render rest = model.render(cams[1], {0, 0, 0});
    REQUIRE(own.width == cams[1].width);
    int differ = 0, inside = 0;
    for (std::size_t p = 0; p < rest.alpha.size(); ++p) {
      const bool in = own.data[p * static_cast<std::size_t>(own.channels)] > 0.5f;
      inside += in, differ += in != (rest.alpha[p] >= 0.5f);
    }
    CHECK(differ == 0);
    CHECK(inside > 50);
  }
  const std::string base = (d / "m.ngp").string() + " --edit " + (d / "start.json").string() + " --cameras " +
                           (d / "cameras.json").string() + " --masks " + (d / "masks").string() + " --resolution 64";
  r = run("cagefit " + base + " -o " + (d / "fit.json").string() + " --report " + (d / "rep.json").string() + " --render-dir " +
              (d / "sheets").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.err, Catch::Contains("(the field's renders)"));
  const nlohmann::json rep = nlohmann::json::parse(test::read_bytes(d / "rep.json"));
  CHECK(rep["scene_kind"] == "radiance field");
  CHECK(rep["fitted_edit"] == "edits[0]");
  INFO(rep.dump(1));
  // The field's own renders through the fitted edit (not the Gaussians the fit worked on) match
  // the masks, far better than the start.
  CHECK(rep["mean_iou_after"].get<double>() >= 0.9);
  CHECK(rep["mean_iou_after"].get<double>() > rep["mean_iou_before"].get<double>() + 0.05);
  for (const auto& v : rep["views"]) CHECK(v.contains("gaussians_iou_after"));
  // The fitted target lifts the end: its mean vertex motion is the truth's within a fifth.
  const Mesh target = read_mesh(d / "fit.edit0.target.obj");
  REQUIRE(target.V.rows() == inner.V.rows());
  const Eigen::RowVector3d mean_move = (target.V - inner.V).colwise().mean();
  INFO("mean motion of the fitted inner cage " << mean_move);
  CHECK(std::abs(mean_move.y() - 0.12) < 0.025);
  CHECK(std::abs(mean_move.x()) < 0.03);
  // The fitted edit file is an edit nerfedit renders.
  r = run("nerfedit " + (d / "fit.json").string() + " -o " + (d / "render").string() + " --quiet", d.path());
  INFO(r.err);
  CHECK(r.code == 0);
  CHECK(fs::exists(d / "sheets" / ("sheet_" + names[0] + ".png")));
  // Errors, each before any work and with nothing written.
  auto fails = [&](const std::string& args, const std::string& says) {
    const test::ToolRun e = run("cagefit " + args, d.path());
    INFO(args << " -> " << e.err);
    CHECK(e.code != 0);
    CHECK_THAT(e.err, Catch::Contains(says));
    CHECK(!fs::exists(d / "bad.json"));
    CHECK(!fs::exists(d / "bad.obj"));
  };
  const std::string cm = " --cameras " + (d / "cameras.json").string() + " --masks " + (d / "masks").string();
  fails((d / "m.ngp").string() + cm + " --cage " + (d / "fit.edit0.inner.obj").string() + " -o " + (d / "bad.obj").string(),
        "a radiance field is fitted through a nested-cage edit");
  fails(base + " -o " + (d / "bad.obj").string(), "with --edit the output is the fitted edit file (.json)");
  fails(base + " --deformed " + (d / "x.ply").string() + " -o " + (d / "bad.json").string(), "--deformed writes a splat scene");
  fails(base + " --cage " + (d / "fit.edit0.inner.obj").string() + " -o " + (d / "bad.json").string(), "give either --cage FILE or --edit FILE");
  // The fitted edit refits (its cages are files now), under another name; an output whose cage
  // files would replace the edit file's own cages is refused before any work.
  r = run("cagefit " + (d / "m.ngp").string() + " --edit " + (d / "fit.json").string() + cm + " --resolution 64 -o " +
              (d / "fit2.json").string() + " --quiet --iterations 4 --rounds 1",
          d.path());
  CHECK(r.code == 0);
  const std::string target_before = test::read_bytes(d / "fit.edit0.target.obj");
  r = run("cagefit " + (d / "m.ngp").string() + " --edit " + (d / "fit.json").string() + cm + " -o " + (d / "fit.json").string() +
              " --quiet",
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("fit.json"));
  CHECK(test::read_bytes(d / "fit.edit0.target.obj") == target_before);
}
