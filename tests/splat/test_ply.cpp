#include <sd/splat/scene_io.h>

#include <catch2/catch.hpp>
#include <cstring>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
void require_same(const Gaussians& a, const Gaussians& b) {
  REQUIRE(a.size() == b.size());
  REQUIRE(a.sh_degree == b.sh_degree);
  // Bit-exact: compare the bytes (NaN-safe, distinguishes −0).
  auto same_bytes = [](const auto& x, const auto& y) {
    return x.size() == y.size() && std::memcmp(x.data(), y.data(), sizeof(float) * x.size()) == 0;
  };
  CHECK(same_bytes(a.means, b.means));
  CHECK(same_bytes(a.rotations, b.rotations));
  CHECK(same_bytes(a.log_scales, b.log_scales));
  CHECK(same_bytes(a.opacity_logits, b.opacity_logits));
  CHECK(same_bytes(a.sh, b.sh));
  REQUIRE(a.extras.size() == b.extras.size());
  for (std::size_t k = 0; k < a.extras.size(); ++k) {
    CHECK(a.extras[k].name == b.extras[k].name);
    CHECK(a.extras[k].type == b.extras[k].type);
    CHECK(a.extras[k].values == b.extras[k].values);
  }
  CHECK(a.comments == b.comments);
}
}  // namespace

TEST_CASE("PLY round trip is bit-exact in every format, extras and comments included", "[splat][ply]") {
  test::TempDir dir;
  for (int degree = 0; degree <= 3; ++degree) {
    test::RandomSceneOptions o;
    o.count = 300;
    o.sh_degree = degree;
    o.extras = true;
    o.seed = 100 + degree;
    Gaussians g = test::random_scene(o);
    g.comments = {"made by a test", "SplatRenderMode: mip"};
    for (PlyFormat f : {PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian, PlyFormat::Ascii}) {
      const fs::path p = dir / ("s" + std::to_string(degree) + "_" + std::to_string(int(f)) + ".ply");
      WriteOptions w;
      w.format = f;
      write_gaussians(p, g, w);
      const Gaussians back = read_gaussians(p);
      CHECK(back.source_format == f);
      require_same(g, back);
    }
  }
}

TEST_CASE("binary and ASCII files of the same scene read identically; re-writing is byte-identical", "[splat][ply]") {
  test::TempDir dir;
  test::RandomSceneOptions o;
  o.count = 200;
  o.extras = true;
  const Gaussians g = test::random_scene(o);
  WriteOptions ascii;
  ascii.format = PlyFormat::Ascii;
  write_gaussians(dir / "b.ply", g);
  write_gaussians(dir / "a.ply", g, ascii);
  require_same(read_gaussians(dir / "b.ply"), read_gaussians(dir / "a.ply"));
  // Read → write without changes reproduces the file byte for byte (same format kept).
  write_gaussians(dir / "b2.ply", read_gaussians(dir / "b.ply"));
  write_gaussians(dir / "a2.ply", read_gaussians(dir / "a.ply"));
  CHECK(test::read_bytes(dir / "b.ply") == test::read_bytes(dir / "b2.ply"));
  CHECK(test::read_bytes(dir / "a.ply") == test::read_bytes(dir / "a2.ply"));
}

TEST_CASE("properties in any order and of any scalar type; f_rest is channel-major", "[splat][ply]") {
  test::TempDir dir;
  // Degree 1: 9 f_rest; rot as double, opacity as uchar, an unknown int property in between.
  std::string header =
      "ply\nformat ascii 1.0\ncomment hand written\nelement vertex 2\n"
      "property double rot_0\nproperty float f_rest_8\nproperty float scale_2\nproperty int label\n"
      "property float z\nproperty float y\nproperty float x\nproperty uchar opacity\n";
  for (int j = 0; j < 8; ++j) header += "property float f_rest_" + std::to_string(j) + "\n";
  header +=
      "property float f_dc_2\nproperty float f_dc_1\nproperty float f_dc_0\n"
      "property float scale_0\nproperty float scale_1\nproperty float rot_1\nproperty float rot_2\n"
      "property float rot_3\nend_header\n";
  std::string body;
  for (int v = 0; v < 2; ++v) {
    body += "1.5 108 -2.5 " + std::to_string(7 + v) + " 3 2 1 4";
    for (int j = 0; j < 8; ++j) body += " " + std::to_string(100 + j + 10 * v);
    body += " 0.3 0.2 0.1 -1 -2 0.5 0.25 0.125\n";
  }
  test::write_text(dir / "odd.ply", header + body);
  const Gaussians g = read_gaussians(dir / "odd.ply");
  REQUIRE(g.size() == 2);
  REQUIRE(g.sh_degree == 1);
  CHECK(g.means.row(0) == Eigen::RowVector3f(1, 2, 3));
  CHECK(g.opacity_logits(0) == 4.0f);
  CHECK(g.rotations.row(0) == Eigen::RowVector4f(1.5f, 0.5f, 0.25f, 0.125f));
  CHECK(g.log_scales.row(0) == Eigen::RowVector3f(-1, -2, -2.5f));
  CHECK(g.sh(0, 0) == 0.1f);
  CHECK(g.sh(0, 2) == 0.3f);
  // f_rest_j = coefficient (j % 3) + 1 of channel j / 3, stored at sh(i, 3*(k)+c).
  for (int j = 0; j < 9; ++j) {
    const float expect = j == 8 ? 108.0f : static_cast<float>(100 + j);
    CHECK(g.sh(0, 3 * (j % 3 + 1) + j / 3) == expect);
  }
  REQUIRE(g.extras.size() == 1);
  CHECK(g.extras[0].name == "label");
  CHECK(g.extras[0].type == PlyType::Int32);
  CHECK(g.extras[0].values == std::vector<double>{7, 8});
  CHECK(g.comments == std::vector<std::string>{"hand written"});
}

TEST_CASE("elements before the vertex element are skipped", "[splat][ply]") {
  test::TempDir dir;
  test::RandomSceneOptions o;
  o.count = 5;
  o.sh_degree = 0;
  const Gaussians g = test::random_scene(o);
  write_gaussians(dir / "plain.ply", g);
  std::string bytes = test::read_bytes(dir / "plain.ply");
  // Insert an element with a list property (two items) before the vertex element.
  const std::string marker = "element vertex";
  std::string hdr = bytes.substr(0, bytes.find("end_header\n") + 11);
  std::string data = bytes.substr(hdr.size());
  hdr.insert(hdr.find(marker), "element meta 2\nproperty uchar kind\nproperty list uchar int values\n");
  std::string meta;
  meta += char(1);
  meta += char(2);
  meta.append(8, '\x07');  // two ints
  meta += char(3);
  meta += char(0);  // empty list
  test::write_text(dir / "meta.ply", hdr + meta + data);
  const Gaussians back = read_gaussians(dir / "meta.ply");
  CHECK(back.means == g.means);
  CHECK(back.sh == g.sh);
}

TEST_CASE("is_gaussian_ply tells splat scenes from meshes", "[splat][ply]") {
  test::TempDir dir;
  test::RandomSceneOptions o;
  o.count = 3;
  write_gaussians(dir / "s.ply", test::random_scene(o));
  test::write_text(dir / "m.ply",
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n0 0 0\n");
  CHECK(is_gaussian_ply(dir / "s.ply"));
  CHECK_FALSE(is_gaussian_ply(dir / "m.ply"));
}
