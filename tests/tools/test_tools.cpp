// The command-line tools end to end: outputs, reports, and one-line errors with a non-zero exit.
#include <catch2/catch.hpp>

#include <sd/core/atomic_file.h>
#include <sd/core/image.h>
#include <sd/core/implicit.h>
#include <sd/core/mesh_check.h>
#include <sd/core/mesh_io.h>
#include <sd/core/winding.h>
#include <sd/splat/camera.h>
#include <sd/splat/scene_io.h>

#include "fixtures.h"

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <sys/wait.h>

using namespace sd;
namespace fs = std::filesystem;

namespace {
struct Run {
  int code;
  std::string err;
};
Run run(const std::string& args, const fs::path& dir) {
  const fs::path errf = dir / "stderr.txt";
  const std::string cmd = std::string(SD_TOOLS_DIR) + "/" + args + " 2> " + errf.string() + " > /dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, test::read_bytes(errf)};
}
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

TEST_CASE("tools fail with a one-line error naming the problem", "[tools][errors]") {
  test::TempDir d;
  test::write_text(d / "bad.ply", "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nend_header\n");
  Run r = run("splatrender " + (d / "bad.ply").string() + " --orbit 2 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  CHECK(r.err.find("bad.ply") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(d / "o/orbit_000.png"));
  r = run("splatrender " + (d / "missing.ply").string() + " --orbit 2 --out " + (d / "o").string(), d.path());
  CHECK(r.code == 1);
  r = run("splatrender " + (d / "bad.ply").string() + " --out " + (d / "o").string(), d.path());
  CHECK(r.code != 0);  // neither --cameras nor --orbit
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
  CHECK(rep["distances"]["hausdorff_relative"].get<double>() > 0);
  CHECK(rep["distances"]["hausdorff_relative"].get<double>() < 0.2);
  CHECK(rep["distances"]["volume_ratio"].get<double>() > 1);
  CHECK(rep["tighten_moves"].get<int>() >= 0);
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
  // Independently: every centre inside the cage, and the torus hole stays open (genus 1 cage).
  CHECK(winding_numbers(cage, g.means.cast<double>()).minCoeff() > 0.5);
  CHECK(winding_number(cage, Eigen::Vector3d::Zero()) < 0.5);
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
  CHECK(j["distances"]["hausdorff_relative"].get<double>() > 0);
  CHECK(j["distances"]["hausdorff_relative"].get<double>() < 0.5);
  CHECK(j["distances"]["area_ratio"].get<double>() > 1);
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
