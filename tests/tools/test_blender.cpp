// The README's Blender round trip, run with the real Blender (Debian's blender, 3.4; ctest label
// "blender"; skipped when it is absent): a cage exported by splatdeform is imported in background
// mode, one vertex is moved by a Python script (tests/blender/edit_cage.py), the mesh is exported
// with the README's settings, and splatdeform takes the result as --target.
#include <sd/core/mesh/io.h>
#include <sd/splat/scene_io.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

TEST_CASE("a cage edited in Blender keeps its vertex order and positions, and splatdeform takes it",
          "[tools][blender][peer]") {
  if (std::system("blender --version > /dev/null 2>&1") != 0)
    return test::skip("blender not installed (bash scripts/install-deps.sh --with-blender)");
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 2000;
  o.sh_degree = 1;
  o.depth_lo = 3.5, o.depth_hi = 4.5, o.spread = 0.15;
  write_gaussians(d / "s.ply", test::random_scene(o));
  test::ToolRun r = test::run_tool("splatdeform " + (d / "s.ply").string() + " --auto-cage 60 --export-cage " +
                                       (d / "cage.obj").string() + " --quiet",
                                   d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string script = (fs::path(SD_SOURCE_DIR) / "tests" / "blender" / "edit_cage.py").string();
  const std::string cmd = "blender -b --factory-startup -noaudio --python " + script + " -- " +
                          (d / "cage.obj").string() + " " + (d / "edit.obj").string() + " 0.05,0.02,0.03 > " +
                          (d / "blender.log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  INFO(test::read_bytes(d / "blender.log"));
  REQUIRE(rc == 0);
  REQUIRE(fs::exists(d / "edit.obj"));
  CHECK(test::read_bytes(d / "edit.obj").find("# Blender 3.") != std::string::npos);

  const Mesh cage = read_mesh(d / "cage.obj"), edit = read_mesh(d / "edit.obj");
  REQUIRE(edit.V.rows() == cage.V.rows());
  CHECK(edit.F == cage.F);  // the same triangles, in the same order
  // Blender's world (Z up) delta (dx, dy, dz) is the file's (dx, dz, −dy) with the default axes.
  const Eigen::RowVector3d expected0 = cage.V.row(0) + Eigen::RowVector3d(0.05, 0.03, -0.02);
  CHECK((edit.V.row(0) - expected0).cwiseAbs().maxCoeff() < 2e-6);
  // Every other vertex where it was, to export precision: Blender holds float32 (a relative
  // 6e-8, through the axis matrices twice) and writes six decimals (5e-7).
  double worst = 0;
  for (Eigen::Index i = 1; i < cage.V.rows(); ++i) {
    const double err = (edit.V.row(i) - cage.V.row(i)).cwiseAbs().maxCoeff();
    worst = std::max(worst, err / (5e-7 + 2.5e-7 * cage.V.row(i).cwiseAbs().maxCoeff()));
  }
  CHECK(worst <= 1.0);

  r = test::run_tool("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "cage.obj").string() + " --target " +
                         (d / "edit.obj").string() + " -o " + (d / "out.ply").string() + " --report " +
                         (d / "r.json").string() + " --quiet",
                     d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["moved"].get<long long>() > 0);
  CHECK(rep["inverted"].get<long long>() == 0);
}
