// splatdeform through a cage and a lattice: outputs, reports, formats, overlays, antialiasing and refusals.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>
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
    "mip-splatting antialiasing: from the command line, the edit file or the scene's comment, the report says which",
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
    const Run r = run("splatrender " + (d / scene).string() + " --orbit 1 --width 32 --height 32 --out " +
                          (d / "out").string() + " --report " + (d / "r.json").string() + " --quiet " + flags,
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
  const nlohmann::json edit = {
      {"splatdeform_edit", 1},
      {"scene", "mip.ply"},
      {"edits",
       {{{"inner", {{"box", {vec(-1, -1, 1), vec(1, 1, 9)}}}},
         {"outer", {{"box", {vec(-2, -2, 0.5), vec(2, 2, 10)}}}},
         {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0.1, 0, 0)}}}}}}}}},
      {"render", {{"cameras", {{"orbit", 1}, {"width", 32}, {"height", 32}}}, {"antialiased", false}}}};
  write_file_atomic(d / "edit.json", edit.dump());
  for (const std::string flags : {"", "--antialiased"}) {
    const Run r = run("splatdeform --edit " + (d / "edit.json").string() + " -o " + (d / "moved.ply").string() +
                          " --report " + (d / "e.json").string() + " --quiet " + flags,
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
  const Run r =
      run("splatdeform --edit " + (d / "bad.json").string() + " -o " + (d / "bad.ply").string() + " --quiet", d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("render.antialiased: must be true or false"));
  CHECK(!fs::exists(d / "bad.ply"));
}

TEST_CASE("splatdeform --lattice: export the nodes, move them with cageedit, deform; affine moves exact",
          "[tools][deform][lattice]") {
  test::TempDir d;
  Rng rng(9);
  Gaussians g = test::random_gaussians(500, 1, rng);
  write_gaussians(d / "s.ply", g);
  const std::string s = (d / "s.ply").string();
  Run r = run("splatdeform " + s + " --lattice 4,3,5 --export-lattice " + (d / "lat.obj").string() + " --report " +
                  (d / "e.json").string(),
              d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const Mesh lat = read_mesh(d / "lat.obj");
  CHECK(lat.V.rows() == 60);
  CHECK(lat.F.rows() == 0);  // nodes and lines only
  CHECK(test::read_bytes(d / "lat.obj").find("\nl ") != std::string::npos);
  // cageedit moves a lattice's nodes like a cage's: all of them by (0.3, −0.2, 0.1).
  r = run("cageedit " + (d / "lat.obj").string() + " --op translate --by 0.3,-0.2,0.1 -o " +
              (d / "moved.obj").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (const char* basis : {"trilinear", "bernstein"}) {
    INFO(basis);
    const fs::path out = d / (std::string(basis) + ".ply");
    r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-basis " + basis + " --lattice-target " +
                (d / "moved.obj").string() + " -o " + out.string() + " --report " + (d / "r.json").string() +
                " --quiet",
            d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Gaussians m = read_gaussians(out);
    const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
    std::size_t inside = 0;
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      const Eigen::Vector3d x = g.means.row(i).cast<double>().transpose();
      const bool in =
          (x.array() >=
           Eigen::Vector3d(rep["lattice"]["box"][0], rep["lattice"]["box"][1], rep["lattice"]["box"][2]).array())
              .all() &&
          (x.array() <=
           Eigen::Vector3d(rep["lattice"]["box"][3], rep["lattice"]["box"][4], rep["lattice"]["box"][5]).array())
              .all();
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
  r = run("splatdeform " + s + " --lattice 4,4,5 --lattice-target " + (d / "moved.obj").string() + " -o " +
              (d / "x.ply").string(),
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("60 nodes, the 4,4,5 lattice has 80"));
  r = run("splatdeform " + s + " --lattice 4,3,5 -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("--lattice needs --export-lattice FILE"));
  r = run("splatdeform " + s + " --lattice 1,3,5 --export-lattice " + (d / "y.obj").string(), d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("2 to 256 nodes per axis"));
  r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-target " + (d / "moved.obj").string() + " -o " +
              (d / "x.ply").string() + " --render-dir " + (d / "rd").string() + " --cage-overlay",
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
  r = run("splatdeform " + s + " --lattice 4,3,5 --lattice-target " + (d / "rd" / "after" / "orbit_001.png").string() +
              " -o " + (d / "x.ply").string() + " --render-dir " + (d / "rd").string() + " --orbit 2",
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("after image " + (d / "rd" / "after" / "orbit_001.png").string() +
                                    " is the --lattice-target"));
  CHECK(test::read_bytes(d / "rd" / "after" / "orbit_001.png") == target_bytes);
  CHECK(!fs::exists(d / "x.ply"));
  CHECK(!fs::exists(d / "rd" / "before"));
}

TEST_CASE("splatdeform reads and writes SPZ and compressed PLY, reporting what the format lost",
          "[tools][deform][formats]") {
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
    CHECK_THAT(r.err, Catch::Contains(std::string("splatdeform: ") + (d / out).string() + ": " +
                                      w["format"].get<std::string>()));
    CHECK_THAT(r.err, Catch::Contains("largest errors: position"));
  }
  const Run bad = run("splatdeform " + (d / "s.spz").string() + " --cage " + (d / "c.obj").string() + " --target " +
                          (d / "t.obj").string() + " -o " + (d / "out.sog").string(),
                      d.path());
  CHECK(bad.code != 0);
  CHECK_THAT(bad.err, Catch::Contains("expected a .ply, .compressed.ply, .spz or .splat file"));
}

TEST_CASE("splatdeform --cage-overlay draws the rest cage before and the target after, and nothing else",
          "[tools][deform]") {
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

TEST_CASE("splatdeform: auto cage, scripted edits, deformed scene, before/after sheets, binding cache",
          "[tools][deform]") {
  test::TempDir d;
  const Gaussians g = limb_scene();
  write_gaussians(d / "limb.ply", g);
  const std::string scene = (d / "limb.ply").string(), cage = (d / "cage.obj").string();
  Run r = run("splatdeform " + scene + " --auto-cage 60 --splat-resolution 40 --export-cage " + cage + " --report " +
                  (d / "auto.json").string() + " --quiet",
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
  r = run("cageedit " + cage + " --op translate --by 0.5,-0.25,0 -o " + (d / "moved.obj").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  r = run("splatdeform " + scene + " --cage " + cage + " --target " + (d / "moved.obj").string() + " -o " +
              (d / "moved.ply").string() + " --quiet",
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
  CHECK(std::any_of(m.extras.begin(), m.extras.end(),
                    [](const ExtraProperty& e) { return e.name == "label" && e.type == PlyType::UInt8; }));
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
  const std::string deform = "splatdeform " + scene + " --cage " + cage + " --target " + (d / "bent.obj").string() +
                             " --bind-cache " + (d / "limb.bind").string() + " --quiet";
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
  r = run("splatdeform " + scene + " --cage " + cage + " --target " + (d / "moved.obj").string() +
              " --coords green -o " + (d / "green.ply").string() + " --report " + (d / "rg.json").string() + " --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "rg.json"))["coords"] == "green");
  const Gaussians gm = read_gaussians(d / "green.ply");
  for (Eigen::Index i = 0; i < g.size(); ++i)
    CHECK((gm.means.row(i) - g.means.row(i) - Eigen::RowVector3f(0.5f, -0.25f, 0)).norm() <
          1e-5);  // a translation is a similarity
}

TEST_CASE("splatdeform and cageedit refuse bad input with one-line errors", "[tools][deform][errors]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const Mesh cage = mesh_implicit(
      [](const Eigen::Vector3d& p) { return std::hypot(p.y(), p.z()) + std::max(std::abs(p.x()) - 1.2, 0.0) - 0.35; },
      Eigen::Vector3d(-1.7, -0.6, -0.6), Eigen::Vector3d(1.7, 0.6, 0.6), 0.15);
  write_mesh(d / "cage.obj", cage);
  Mesh fewer = cage;
  fewer.V = cage.V.topRows(cage.V.rows() - 1);
  fewer.F.resize(0, 3);
  write_file_atomic(d / "fewer.obj", [&] {
    std::string s;
    for (Eigen::Index i = 0; i < fewer.V.rows(); ++i)
      s += "v " + std::to_string(fewer.V(i, 0)) + " " + std::to_string(fewer.V(i, 1)) + " " +
           std::to_string(fewer.V(i, 2)) + "\n";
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
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + (d / "fewer.obj").string() + " -o " +
                   (d / "o.ply").string(),
               "fewer.obj has " + std::to_string(cage.V.rows() - 1) + " vertices, " + c + " has " +
                   std::to_string(cage.V.rows()));
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c + " -o " + scene,
               "inputs are never overwritten");
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c, "--target FILE -o OUT");
  Mesh open = cage;
  open.F = cage.F.topRows(cage.F.rows() - 1);
  write_mesh(d / "open.obj", open);
  expect_error("splatdeform " + scene + " --cage " + (d / "open.obj").string() + " --target " +
                   (d / "open.obj").string() + " -o " + (d / "o.ply").string(),
               "closed, manifold");
  write_file_atomic(d / "junk.bind", "not a binding at all, just some bytes to fill the header out to sixty-four");
  expect_error("splatdeform " + scene + " --cage " + c + " --target " + c + " -o " + (d / "o.ply").string() +
                   " --bind-cache " + (d / "junk.bind").string(),
               "wrong magic");
  expect_error("splatdeform " + scene + " --auto-cage 50", "--export-cage");
  expect_error("cageedit " + c + " --op twist --region sphere:9,9,9,0.1 --angle 30 -o " + (d / "e.obj").string(),
               "selects no cage vertex");
  expect_error("cageedit " + c + " --op bend --region plane:1,0,0,0 --along x --center 5,0,0 --angle 30 -o " +
                   (d / "e.obj").string(),
               "move the centre");
  expect_error("cageedit " + c + " --op rotate --axis 1,2 --angle 30 -o " + (d / "e.obj").string(), "--axis '1,2'");
  expect_error("cageedit " + c + " --op scale --factor 2 --region cone:1,2 -o " + (d / "e.obj").string(),
               "unknown kind 'cone'");
  // An op without its parameter, a parameter of another op, a non-finite angle: refused, not a no-op.
  expect_error("cageedit " + c + " --op translate -o " + (d / "e.obj").string(), "--op translate needs --by");
  expect_error("cageedit " + c + " --op rotate --axis z -o " + (d / "e.obj").string(), "--op rotate needs --angle");
  expect_error("cageedit " + c + " --op scale --factor 2 --by 1,0,0 -o " + (d / "e.obj").string(),
               "--by does not apply to --op scale");
  expect_error("cageedit " + c + " --op rotate --axis z --angle nan -o " + (d / "e.obj").string(),
               "--angle: must be a finite number, not nan");
  expect_error("cageedit " + c + " --op twist --axis z --angle inf -o " + (d / "e.obj").string(),
               "--angle: must be a finite number, not inf");
  CHECK_FALSE(fs::exists(d / "e.obj"));
  expect_error("cageedit " + c + " --op scale --factor 2 -o " + c, "is the input cage");
  CHECK(!fs::exists(d / "o.ply"));
  CHECK(!fs::exists(d / "e.obj"));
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
  for (int k = 0; k < 12; ++k)
    m.F.row(fb + k) << static_cast<int>(base + f[k][0]), static_cast<int>(base + f[k][1]),
        static_cast<int>(base + f[k][2]);
}
}  // namespace

TEST_CASE("splatdeform refuses a rest cage that intersects itself and reports a target that does",
          "[tools][deform][errors]") {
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
  Run r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "two.obj").string() + " --target " +
                  (d / "two.obj").string() + " -o " + (d / "o.ply").string() + " --quiet",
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
  r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "box.obj").string() + " --target " +
              (d / "pierced.obj").string() + " -o " + (d / "o.ply").string() + " --report " + (d / "r.json").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.find("pierced.obj intersects itself") != std::string::npos);
  const auto j = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  REQUIRE(j["target_self_intersection"].is_array());
  CHECK(j["target_self_intersection"].size() == 2);
  r = run("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "box.obj").string() + " --target " +
              (d / "box.obj").string() + " -o " + (d / "o2.ply").string() + " --report " + (d / "r2.json").string() +
              " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "r2.json"))["target_self_intersection"].is_null());
}

TEST_CASE("splatdeform --binding grid: the exact run's scene within the tolerance, the grid's figures reported",
          "[tools][grid]") {
  test::TempDir d;
  // The limb, 20 times as dense (40,000 Gaussians): a grid of 48 cells along it has fewer nodes
  // than half the Gaussians, so it is built.
  {
    const Gaussians limb = limb_scene();
    Gaussians dense = limb;
    dense.resize(20 * limb.size(), limb.sh_degree);
    Rng rng(4);
    for (Eigen::Index i = 0; i < dense.size(); ++i) {
      const Eigen::Index k = i % limb.size();
      dense.means.row(i) = limb.means.row(k) + 0.01f * Eigen::RowVector3f(static_cast<float>(rng.normal()),
                                                                          static_cast<float>(rng.normal()),
                                                                          static_cast<float>(rng.normal()));
      dense.rotations.row(i) = limb.rotations.row(k), dense.log_scales.row(i) = limb.log_scales.row(k);
      dense.opacity_logits(i) = limb.opacity_logits(k), dense.sh.row(i) = limb.sh.row(k);
    }
    dense.extras.clear();
    write_gaussians(d / "limb.ply", dense);
  }
  const std::string D = d.path().string() + "/";
  Run r = run("splatdeform " + D + "limb.ply --auto-cage 120 --export-cage " + D + "cage.obj --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  r = run("cageedit " + D +
              "cage.obj --op bend --region box:0,-1,-1,2,1,1 --axis z --along 1,0,0 --center 0,0,0 "
              "--angle 40 -o " +
              D + "bent.obj --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const std::string common = "splatdeform " + D + "limb.ply --cage " + D + "cage.obj --target " + D + "bent.obj ";
  r = run(common + "-o " + D + "exact.ply --quiet", d.path());
  REQUIRE(r.code == 0);
  r = run(common + "-o " + D + "grid.ply --binding grid --grid-cells 48 --report " + D + "r.json --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  REQUIRE(rep["binding"]["kind"] == "grid");
  const auto& grid = rep["binding"]["grid"];
  CHECK(grid["nodes"].get<int>() > 1000);
  CHECK(grid["gaussians_interpolated"].get<int>() + grid["gaussians_exact"].get<int>() == 40000);
  CHECK(grid["gaussians_interpolated"].get<int>() > 2000);  // the limb is thin: its core (2,716)
  CHECK(grid["estimated_max_position_error"].get<double>() <= 1e-5);
  const Gaussians a = read_gaussians(d / "exact.ply"), b = read_gaussians(d / "grid.ply");
  REQUIRE(a.size() == b.size());
  const Mesh cage = read_mesh(d / "cage.obj");
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  double worst = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    worst = std::max(worst, static_cast<double>((a.means.row(i) - b.means.row(i)).norm()) / diag);
  CHECK(worst < 3e-5);
  // A grid of more nodes than half the Gaussians is not built: all exact, the exact run's scene.
  r = run(common + "-o " + D + "fine.ply --binding grid --grid-cells 1024 --report " + D + "f.json --quiet", d.path());
  REQUIRE(r.code == 0);
  const auto fine = nlohmann::json::parse(test::read_bytes(d / "f.json"));
  CHECK(fine["binding"]["grid"]["nodes"] == 0);
  CHECK(fine["binding"]["grid"]["gaussians_exact"] == 40000);
  CHECK(read_gaussians(d / "fine.ply").means == a.means);
  // The grid is the default binding: the same scene as --binding grid.
  r = run(common + "-o " + D + "default.ply --grid-cells 48 --quiet", d.path());
  REQUIRE(r.code == 0);
  CHECK(read_gaussians(d / "default.ply").means == b.means);
  // The cache file: written by the first run, read by the second (the same scene to the bit, the
  // report says so); one made with other grid options, an exact binding's, and a corrupt one are
  // refused with one line naming the file, before anything is written.
  const std::string cached = common + "--grid-cells 48 --bind-cache " + D + "grid.bind ";
  r = run(cached + "-o " + D + "c1.ply --report " + D + "c1.json --quiet", d.path());
  REQUIRE(r.code == 0);
  CHECK(nlohmann::json::parse(test::read_bytes(d / "c1.json"))["binding"]["cache_written"] == true);
  r = run(cached + "-o " + D + "c2.ply --report " + D + "c2.json --quiet", d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto c2 = nlohmann::json::parse(test::read_bytes(d / "c2.json"));
  CHECK(c2["binding"]["cache_read"] == true);
  CHECK(c2["binding"]["grid"]["gaussians_interpolated"] == grid["gaussians_interpolated"]);
  CHECK(test::read_bytes(d / "c2.ply") == test::read_bytes(d / "grid.ply"));
  r = run(common + "-o " + D + "exact2.ply --binding exact --bind-cache " + D + "exact.bind --quiet", d.path());
  REQUIRE(r.code == 0);
  std::string flipped = test::read_bytes(d / "grid.bind");
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  test::write_text(d / "flipped.bind", flipped);
  for (const auto& [bad, text] : std::vector<std::pair<std::string, std::string>>{
           {"--jacobian sampled", "--jacobian exact"},
           {"--tolerance 0", "--tolerance"},
           {"--bind-cache " + D + "grid.bind --grid-cells 40", "other grid options"},
           {"--bind-cache " + D + "flipped.bind --grid-cells 48", "checksum"}}) {
    INFO(bad);
    const Run e = run(common + "-o " + D + "x.ply --binding grid " + bad + " --quiet", d.path());
    INFO(e.err);
    CHECK(e.code == (bad == "--tolerance 0" ? 2 : 1));
    CHECK(e.err.find(text) != std::string::npos);
    CHECK(std::count(e.err.begin(), e.err.end(), '\n') == 1);
    CHECK_FALSE(fs::exists(d / "x.ply"));
  }
  // An exact binding's cache is read by the exact binding, whichever was asked for (and the sampled
  // Jacobian, without --binding, takes the exact path by itself).
  r = run(common + "-o " + D + "exact3.ply --binding grid --bind-cache " + D + "exact.bind --report " + D +
              "e3.json --quiet",
          d.path());
  CHECK(r.code == 0);
  const auto e3 = nlohmann::json::parse(test::read_bytes(d / "e3.json"));
  CHECK(e3["binding"]["kind"] == "exact");
  CHECK(e3["binding"]["cache_read"] == true);
  CHECK(read_gaussians(d / "exact3.ply").means == a.means);
  r = run(common + "-o " + D + "sampled.ply --jacobian sampled --quiet", d.path());
  CHECK(r.code == 0);
}
