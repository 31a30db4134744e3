#include <sd/core/error.h>
#include <sd/splat/scene_io.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>

#include "fixtures.h"

using namespace sd;

TEST_CASE(".splat round trip within its quantization", "[splat][splatfile]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 400;
  o.sh_degree = 2;
  Gaussians g = test::random_scene(o);
  // Keep colours and opacities inside what 8 bits can hold.
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    for (int c = 0; c < 3; ++c) g.sh(i, c) = std::clamp(g.sh(i, c), -1.7f, 1.7f);
    g.opacity_logits(i) = std::clamp(g.opacity_logits(i), -5.0f, 5.0f);
  }
  write_gaussians(d / "s.splat", g);
  CHECK(std::filesystem::file_size(d / "s.splat") == 32u * 400u);
  const Gaussians b = read_gaussians(d / "s.splat");
  REQUIRE(b.size() == g.size());
  CHECK(b.sh_degree == 0);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    CHECK(b.means.row(i) == g.means.row(i));  // float32: exact
    for (int a = 0; a < 3; ++a) CHECK(b.log_scales(i, a) == Approx(g.log_scales(i, a)).margin(1e-5));
    for (int c = 0; c < 3; ++c) {
      const float col = 0.5f + kShC0 * g.sh(i, c), colb = 0.5f + kShC0 * b.sh(i, c);
      CHECK(std::abs(colb - std::clamp(col, 0.0f, 1.0f)) <= 0.5f / 255.0f + 1e-6f);
    }
    CHECK(std::abs(sigmoid(b.opacity_logits(i)) - sigmoid(g.opacity_logits(i))) <= 0.5f / 255.0f + 1e-6f);
    // Quaternions agree up to sign and 8-bit quantization (step 1/128 per component).
    Eigen::Vector4f q = g.rotations.row(i).normalized(), qb = b.rotations.row(i).normalized();
    CHECK(std::abs(q.dot(qb)) > 0.99f);
  }
}

TEST_CASE(".splat files whose size is not a multiple of 32 are rejected", "[splat][splatfile][errors]") {
  test::TempDir d;
  test::write_text(d / "bad.splat", std::string(33, '\0'));
  CHECK_THROWS_AS(read_gaussians(d / "bad.splat"), InvalidInput);
  test::write_text(d / "empty.splat", "");
  CHECK(read_gaussians(d / "empty.splat").size() == 0);
}

TEST_CASE(
    ".splat records with a zero rotation or a negative scale are refused, or dropped when asked; a zero scale is kept",
    "[splat][splatfile][errors]") {
  test::TempDir d;
  // Three records: a good one, one whose rotation bytes are all 128 (a zero quaternion), one with
  // a negative scale (no log-scale).
  auto record = [](float scale, unsigned char rot) {
    std::string r(32, '\0');
    const float v[6] = {0.1f, 0.2f, 0.3f, scale, scale, scale};
    std::memcpy(r.data(), v, sizeof v);
    for (int c = 24; c < 28; ++c) r[c] = static_cast<char>(200);
    r[28] = static_cast<char>(rot), r[29] = r[30] = r[31] = static_cast<char>(128);
    return r;
  };
  test::write_text(d / "s.splat", record(0.5f, 255) + record(0.5f, 128) + record(-0.5f, 255));
  CHECK_THROWS_WITH(read_gaussians(d / "s.splat"),
                    Catch::Contains("s.splat") &&
                        Catch::Contains("1 Gaussians have NaN/Inf values (first: vertex 2)") &&
                        Catch::Contains("1 have a zero quaternion (first: vertex 1)"));
  ReadOptions o;
  o.drop_invalid = true;
  const LoadedScene s = load_gaussians(d / "s.splat", o);
  CHECK(s.gaussians.size() == 1);
  CHECK(s.stats.read == 3);
  CHECK(s.stats.dropped_zero_quaternion == 1);
  CHECK(s.stats.dropped_nonfinite == 1);
  // A zero scale is a log-scale of −inf, accepted like an opacity of 0: a flat Gaussian.
  test::write_text(d / "flat.splat", record(0.5f, 255) + record(0.0f, 255));
  const Gaussians flat = read_gaussians(d / "flat.splat");
  REQUIRE(flat.size() == 2);
  CHECK(flat.log_scales(1, 0) == -std::numeric_limits<float>::infinity());
  CHECK(std::isfinite(flat.log_scales(0, 0)));
}

TEST_CASE("the ecosystem's other scene formats are refused by name, with the way to convert them", "[splat][errors]") {
  test::TempDir d;
  struct Case {
    std::string file, bytes, says;
  };
  const std::string ply_bytes = "ply\nformat binary_little_endian 1.0\n";
  for (const Case& c : {Case{"c.glb", "glTF\x02\x00\x00\x00", "glb / glTF splat scenes are not read"},
                        Case{"d.ksplat", "xxxxxxxx", "ksplat scenes are not read"},
                        Case{"e.lcc", "xxxxxxxx", "LCC (XGrids) scenes are not read"},
                        Case{"f.csv", "x,y,z\n0,0,0\n", "CSV scenes are not read"},
                        Case{"lod-meta.json", "{}", "SOG level-of-detail (lod-meta.json) scenes are not read"},
                        // By their first bytes whatever the name.
                        Case{"h.dat", "glTFxxxx", "glb / glTF splat"}}) {
    test::write_text(d / c.file, c.bytes);
    INFO(c.file);
    CHECK_THROWS_WITH(read_gaussians(d / c.file), Catch::Contains((d / c.file).string()) && Catch::Contains(c.says));
    if (c.file != "f.csv")
      CHECK_THROWS_WITH(read_gaussians(d / c.file), Catch::Contains("splat-transform " + c.file + " "));
  }
  // A PLY named .ply is still parsed as one (its own error, not a format hint).
  test::write_text(d / "short.ply", ply_bytes);
  CHECK_THROWS_WITH(read_gaussians(d / "short.ply"), !Catch::Contains("are not read"));
}
