// splatdeform --edit: edit files on splat scenes, nested cages and lattices.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/splat/camera.h>
#include <sd/splat/edit/apply.h>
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

TEST_CASE("an edit file's lattice edit moves a splat scene; fields and cage fitting refuse it",
          "[tools][edit][lattice]") {
  test::TempDir d;
  Rng rng(13);
  Gaussians g = test::random_gaussians(400, 1, rng);
  write_gaussians(d / "s.ply", g);
  auto vec = [](double a, double b, double c) { return nlohmann::json::array({a, b, c}); };
  // A lattice over [-1, 1]³: the nodes with x ≥ 0 (a region, as cageedit takes it) move by +0.25 in y.
  nlohmann::json edit = {
      {"splatdeform_edit", 1},
      {"scene", "s.ply"},
      {"edits",
       {{{"name", "lattice lift"},
         {"lattice", {{"nodes", {3, 3, 3}}, {"box", {vec(-1, -1, -1), vec(1, 1, 1)}}}},
         {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, 0.25, 0)}, {"region", "plane:1,0,0,-0.001"}}}}}}}}},
      {"render", {{"cameras", {{"orbit", 1}, {"width", 32}, {"height", 32}}}}}};
  write_file_atomic(d / "lat.json", edit.dump());
  Run r = run("splatdeform --edit " + (d / "lat.json").string() + " -o " + (d / "out.ply").string() + " --report " +
                  (d / "r.json").string() + " --render-dir " + (d / "rd").string() + " --frames 2 --quiet",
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
  r = run("splatdeform --edit " + (d / "auto.json").string() + " -o " + (d / "auto.ply").string() + " --quiet",
          d.path());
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
  CHECK_THROWS_WITH(edit_maps(spec),
                    Catch::Contains("edits[0]: a lattice edit moves a splat scene (splatdeform --edit)"));
  CHECK(edit_chain(spec).size() == 1);
}

TEST_CASE("splatdeform --edit: the edit file's forward map on a splat scene; an identity edit changes nothing",
          "[tools][edit]") {
  test::TempDir d;
  const Gaussians g = limb_scene();
  write_gaussians(d / "limb.ply", g);
  const Eigen::Vector3d lo = g.means.colwise().minCoeff().cast<double>().transpose(),
                        hi = g.means.colwise().maxCoeff().cast<double>().transpose();
  const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo) + Eigen::Vector3d::Constant(1e-3);
  auto vec = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  const Eigen::Vector3d ilo = c - 0.4 * h, ihi = c + 0.4 * h, by(0.3 * h.x(), 0, 0);
  auto edit = [&](const Eigen::Vector3d& move) {
    return nlohmann::json{{"splatdeform_edit", 1},
                          {"scene", "limb.ply"},
                          {"edits",
                           {{{"inner", {{"box", {vec(ilo), vec(ihi)}}}},
                             {"outer", {{"box", {vec(c - 2.0 * h), vec(c + 2.0 * h)}}}},
                             {"target", {{"ops", {{{"op", "translate"}, {"by", vec(move)}}}}}},
                             {"mode", "discrete"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "move.json", edit(by).dump());
  write_file_atomic(d / "same.json", edit(Eigen::Vector3d::Zero()).dump());
  Run r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "moved.ply").string() +
                  " --render-dir " + (d / "rd").string() + " --report " + (d / "r.json").string() + " --quiet",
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
  r = run("splatdeform --edit " + (d / "same.json").string() + " -o " + (d / "same.ply").string() + " --quiet",
          d.path());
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
    r = run("splatdeform --edit " + (d / "auto.json").string() + " -o " + (d / "auto.ply").string() + " --report " +
                (d / "a.json").string() + " --quiet",
            d.path());
    INFO(r.err);
    REQUIRE(r.code == 0);
    const auto arep = nlohmann::json::parse(test::read_bytes(d / "a.json"));
    CHECK(arep["moved"].get<int>() >= inside);  // everything in the region, and what the cage's margin takes along
  }
  // An animation: frame 0 renders the rest scene, the last the full edit, to the bit; a shard
  // renders its frames alone; frames without --render-dir are refused.
  r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "m2.ply").string() + " --render-dir " +
              (d / "an").string() + " --frames 4 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  for (const char* view : {"orbit_000", "orbit_001"}) {
    const std::string v = view;
    CHECK(test::read_bytes(d / "an" / "frames" / (v + "_0000.png")) ==
          test::read_bytes(d / "an" / "before" / (v + ".png")));
    CHECK(test::read_bytes(d / "an" / "frames" / (v + "_0003.png")) ==
          test::read_bytes(d / "an" / "after" / (v + ".png")));
  }
  r = run("splatdeform --edit " + (d / "move.json").string() + " --render-dir " + (d / "sh").string() +
              " --frames 4 --frame-range 1:3 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  CHECK(!fs::exists(d / "sh" / "after"));
  CHECK(!fs::exists(d / "sh" / "frames" / "orbit_000_0003.png"));
  CHECK(test::read_bytes(d / "sh" / "frames" / "orbit_001_0002.png") ==
        test::read_bytes(d / "an" / "frames" / "orbit_001_0002.png"));
  r = run("splatdeform --edit " + (d / "move.json").string() + " -o " + (d / "m3.ply").string() + " --frames 4",
          d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("needs --render-dir"));
  // A field checkpoint is not a splat scene; --edit with --cage is a usage error.
  nlohmann::json field = edit(by);
  field["scene"] = "m.ngp";
  write_file_atomic(d / "field.json", field.dump());
  r = run("splatdeform --edit " + (d / "field.json").string() + " -o " + (d / "x.ply").string(), d.path());
  CHECK(r.code == 1);
  CHECK_THAT(r.err, Catch::Contains("m.ngp is not a splat scene"));
  r = run("splatdeform --edit " + (d / "move.json").string() + " --cage " + (d / "limb.ply").string() + " -o " +
              (d / "y.ply").string(),
          d.path());
  CHECK(r.code == 2);
  CHECK(!fs::exists(d / "x.ply"));
  CHECK(!fs::exists(d / "y.ply"));
}
