// splatrender: orbits and cameras, and OpenImageIO loaded only by tools that touch images.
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
#include "tool_test.h"

using namespace sd;
namespace fs = std::filesystem;
using test::Run;
using test::run;

TEST_CASE("splatrender renders an orbit with cameras.json and a report", "[tools]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 300;
  o.sh_degree = 1;
  write_gaussians(d / "s.ply", test::random_scene(o));
  const fs::path out = d / "out";
  const Run r = run("splatrender " + (d / "s.ply").string() + " --orbit 3 --width 64 --height 48 --out " +
                        out.string() + " --report " + (d / "r.json").string() + " --quiet",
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
  const Run ok = run("splatrender " + (d / "s.ply").string() + " --orbit 1 --width 16 --height 16 --out " +
                         (d / "o").string() + " --quiet",
                     d.path());
  CHECK(ok.code == 0);
  CHECK(read_image(d / "o/orbit_000.png").width == 16);
}
