// cageedit: scripted cage edits, exact on what the region selects, in the file's frame or SuperSplat's.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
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

namespace {
// splat-transform's -r 10,25,-40 in file coordinates: Rz(z)·Ry(−y)·Rx(−x) (the README's mapping;
// -t a,b,c moves by (−a, −b, c)).
constexpr double kRx = 10, kRy = 25, kRz = -40;
Eigen::Matrix3d playcanvas_rotation() {
  return (Eigen::AngleAxisd(kRz * M_PI / 180, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(-kRy * M_PI / 180, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(-kRx * M_PI / 180, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// An edit file in SuperSplat's frame (that rotation, then a translation by 0.1,0.2,0.3 typed
// there) applied by splatdeform --edit to a random SH-3 scene written as dir/s.ply: the scene
// in `scene`, the edited one returned.
Gaussians playcanvas_edit(const test::TempDir& d, Gaussians& scene) {
  Rng rng(3);
  scene = test::random_gaussians(200, 3, rng);
  scene.means *= 0.3f;
  write_gaussians(d / "s.ply", scene);
  auto vec = [](double a, double b, double c) { return nlohmann::json::array({a, b, c}); };
  const nlohmann::json edit = {{"splatdeform_edit", 1},
                               {"scene", "s.ply"},
                               {"frame", "playcanvas"},
                               {"edits",
                                {{{"inner", {{"box", {vec(-2, -2, -2), vec(2, 2, 2)}}}},
                                  {"outer", {{"box", {vec(-6, -6, -6), vec(6, 6, 6)}}}},
                                  {"target",
                                   {{"ops",
                                     {{{"op", "rotate"}, {"euler", vec(kRx, kRy, kRz)}, {"center", vec(0, 0, 0)}},
                                      {{"op", "translate"}, {"by", vec(0.1, 0.2, 0.3)}}}}}},
                                  {"mode", "discrete"}}}}};
  write_file_atomic(d / "pc.json", edit.dump());
  const Run e =
      run("splatdeform --edit " + (d / "pc.json").string() + " -o " + (d / "pc.ply").string() + " --quiet", d.path());
  INFO(e.err);
  REQUIRE(e.code == 0);
  return read_gaussians(d / "pc.ply");
}
}  // namespace

TEST_CASE("cageedit and the edit file take SuperSplat's frame: (x, y, z) there is (-x, -y, z) here",
          "[tools][deform][frame]") {
  test::TempDir d;
  const Mesh cage = box_mesh(Eigen::Vector3d(0.2, -0.4, 0.1), Eigen::Vector3d(1.3, 0.5, 0.9));
  write_mesh(d / "c.obj", cage);
  const std::string c = (d / "c.obj").string();
  // The README's mapping: splat-transform's -r x,y,z is Rz(z)·Ry(−y)·Rx(−x) in file coordinates,
  // -t a,b,c moves by (−a, −b, c).
  const Eigen::Matrix3d R = playcanvas_rotation();
  REQUIRE(run("cageedit " + c + " --frame playcanvas --op rotate --euler 10,25,-40 --center 0,0,0 -o " +
                  (d / "r.obj").string() + " --quiet",
              d.path())
              .code == 0);
  REQUIRE(run("cageedit " + c + " --frame playcanvas --op translate --by 0.1,0.2,0.3 -o " + (d / "t.obj").string() +
                  " --quiet",
              d.path())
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
  REQUIRE(run("cageedit " + c + " --op translate --by 0.1,0.2,0.3 -o " + (d / "f.obj").string() + " --quiet", d.path())
              .code == 0);
  CHECK((read_mesh(d / "f.obj").V.row(0) - cage.V.row(0) - Eigen::RowVector3d(0.1, 0.2, 0.3)).norm() < 1e-6);
  const Run bad =
      run("cageedit " + c + " --op translate --by 1,0,0 --euler 1,2,3 -o " + (d / "x.obj").string(), d.path());
  CHECK(bad.code != 0);
  CHECK_THAT(bad.err, Catch::Contains("--euler does not apply to --op translate"));
  CHECK(!fs::exists(d / "x.obj"));

  // The edit file: "frame": "playcanvas" turns its boxes and ops the same way.
  Gaussians scene;
  const Gaussians moved = playcanvas_edit(d, scene);
  for (Eigen::Index i = 0; i < scene.size(); ++i) {
    const Eigen::Vector3d x = scene.means.row(i).cast<double>().transpose();
    CHECK((moved.means.row(i).cast<double>().transpose() - (R * x + Eigen::Vector3d(-0.1, -0.2, 0.3))).norm() < 1e-5);
  }
}
TEST_CASE("the edit file in SuperSplat's frame moves a scene as splat-transform -r -t does, SH included",
          "[tools][frame][node][peer]") {
  const fs::path st = fs::path(SD_SOURCE_DIR) / ".node-tools" / "node_modules" / ".bin" / "splat-transform";
  if (!fs::exists(st)) return test::skip("splat-transform not installed (scripts/install-deps.sh --with-node-tools)");
  test::TempDir d;
  Gaussians scene;
  const Gaussians moved = playcanvas_edit(d, scene);
  const std::string cmd = st.string() + " -q -w " + (d / "s.ply").string() + " -r 10,25,-40 -t 0.1,0.2,0.3 " +
                          (d / "st.ply").string() + " > " + (d / "st.log").string() + " 2>&1";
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
  const Mesh cage = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 1.0; },
                                  Eigen::Vector3d::Constant(-1.3), Eigen::Vector3d::Constant(1.3), 0.4);
  write_mesh(d / "c.obj", cage);
  const std::string c = (d / "c.obj").string();
  REQUIRE(
      run("cageedit " + c + " --op rotate --axis z --angle 90 --center 0,0,0 -o " + (d / "r.obj").string() + " --quiet",
          d.path())
          .code == 0);
  const Mesh r = read_mesh(d / "r.obj");
  REQUIRE(r.V.rows() == cage.V.rows());
  CHECK(r.F == cage.F);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    CHECK(r.V(i, 0) == Approx(-cage.V(i, 1)).margin(1e-5));
    CHECK(r.V(i, 1) == Approx(cage.V(i, 0)).margin(1e-5));
    CHECK(r.V(i, 2) == Approx(cage.V(i, 2)).margin(1e-5));
  }
  REQUIRE(run("cageedit " + c + " --op scale --factor 2,1,1 --region indices:0,3 --center 0,0,0 -o " +
                  (d / "s.obj").string() + " --quiet",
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
