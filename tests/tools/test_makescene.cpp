// makescene: deterministic scenes with their closed meshes.
#include <sd/core/file.h>
#include <sd/core/image/image.h>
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

TEST_CASE("makescene is deterministic and writes a scene plus its closed mesh", "[tools][slow]") {
  test::TempDir d;
  const std::string recipe = std::string(SD_SOURCE_DIR) + "/scenes/creature.json";
  for (const char* name : {"a", "b"}) {
    const Run r =
        run("makescene " + recipe + " -o " + (d / (std::string(name) + ".ply")).string() + " --gaussians 20000 --quiet",
            d.path());
    REQUIRE(r.code == 0);
  }
  CHECK(test::read_bytes(d / "a.ply") == test::read_bytes(d / "b.ply"));
  const Gaussians g = read_gaussians(d / "a.ply");
  CHECK(g.size() == 20000);
  CHECK(g.sh_degree >= 1);
  CHECK(fs::exists(d / "a.obj"));
}
