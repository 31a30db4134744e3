// cagebuild: verified cages for meshes, messy meshes, parts, splat scenes and polygons.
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
using test::Run;
using test::run;

TEST_CASE("cagebuild builds a verified cage and reports it", "[tools]") {
  test::TempDir d;
  const Mesh m =
      mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.25; },
                    Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.06);
  write_mesh(d / "torus.off", m);
  const Run r = run("cagebuild " + (d / "torus.off").string() + " --vertices 64 --verify -o " +
                        (d / "cage.obj").string() + " --report " + (d / "r.json").string() + " --quiet",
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
  const Run r =
      run("cagebuild " + (d / "s.obj").string() + " --region sphere:0.8,0,0,0.45 --vertices 30 --proxy-offset 0.05" +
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
    g.means.row(i) << static_cast<float>((0.6 + 0.25 * std::cos(v)) * std::cos(u)),
        static_cast<float>(0.25 * std::sin(v)), static_cast<float>((0.6 + 0.25 * std::cos(v)) * std::sin(u));
    g.log_scales.row(i) << std::log(0.04f), std::log(0.04f), std::log(0.01f);
    g.opacity_logits(i) = 1.0f;
  }
  write_gaussians(d / "torus.ply", g);
  const Run r = run("cagebuild " + (d / "torus.ply").string() + " --vertices 80 --splat-resolution 40 --verify -o " +
                        (d / "cage.obj").string() + " --report " + (d / "r.json").string() + " --quiet",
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
    const Run b = run("cagebuild " + (d / "torus.ply").string() + " --vertices 80 --splat-resolution 40 " + flags +
                          " --verify -o " + (d / (name + ".obj")).string() + " --report " +
                          (d / (name + ".json")).string() + " --quiet",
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
  CHECK(three["splat_proxy"]["surface_grid_step"].get<double>() ==
        Approx(3 * three["splat_proxy"]["grid_step"].get<double>()));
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
  r = run("cagebuild " + (d / "mask.png").string() + " --vertices 12 --verify -o " + (d / "mask.txt").string() +
              " --report " + (d / "m.json").string() + " --quiet",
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
