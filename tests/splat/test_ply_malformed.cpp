#include <sd/core/error.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/rng.h>
#include <sd/splat/deform.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/transport.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
const char* kProps =
    "property float x\nproperty float y\nproperty float z\nproperty float f_dc_0\nproperty float f_dc_1\n"
    "property float f_dc_2\nproperty float opacity\nproperty float scale_0\nproperty float scale_1\n"
    "property float scale_2\nproperty float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\n";
const char* kRow = "0 0 1 0.1 0.2 0.3 0 -3 -3 -3 1 0 0 0\n";

std::string ascii_ply(int n, const std::string& props = kProps, const std::string& rows = "") {
  std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) + "\n" + props + "end_header\n";
  if (rows.empty())
    for (int i = 0; i < n; ++i) s += kRow;
  else
    s += rows;
  return s;
}

// Expects InvalidInput whose message names the file and contains `needle`.
void expect_invalid(const fs::path& p, const std::string& needle, const ReadOptions& o = {}) {
  try {
    read_gaussians(p, o);
    FAIL("accepted malformed file: " << p);
  } catch (const InvalidInput& e) {
    const std::string msg = e.what();
    CHECK(msg.find(p.string()) != std::string::npos);
    CHECK_THAT(msg, Catch::Contains(needle));
  }
}
}  // namespace

TEST_CASE("malformed headers are rejected with a reason", "[splat][ply][errors]") {
  test::TempDir d;
  test::write_text(d / "magic.ply", "plx\nformat ascii 1.0\n");
  expect_invalid(d / "magic.ply", "magic");
  test::write_text(d / "fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
  expect_invalid(d / "fmt.ply", "unknown PLY format");
  test::write_text(d / "noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  expect_invalid(d / "noend.ply", "end_header");
  test::write_text(d / "type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n");
  expect_invalid(d / "type.ply", "unknown property type");
  test::write_text(d / "count.ply", "ply\nformat ascii 1.0\nelement vertex -5\nend_header\n");
  expect_invalid(d / "count.ply", "invalid count");
  test::write_text(d / "novertex.ply", "ply\nformat ascii 1.0\nelement face 0\nend_header\n");
  expect_invalid(d / "novertex.ply", "no 'vertex' element");
  test::write_text(d / "list.ply", ascii_ply(1, std::string(kProps) + "property list uchar int idx\n"));
  expect_invalid(d / "list.ply", "list property");
  test::write_text(d / "dup.ply", ascii_ply(1, std::string(kProps) + "property float x\n"));
  expect_invalid(d / "dup.ply", "duplicate property");
  std::string header_garbage = "ply\n";
  header_garbage.append(2 << 20, 'a');
  test::write_text(d / "long.ply", header_garbage);
  expect_invalid(d / "long.ply", "PLY header line longer than 4096 characters");
}

TEST_CASE("missing properties and bad f_rest counts", "[splat][ply][errors]") {
  test::TempDir d;
  std::string no_opacity = kProps;
  no_opacity.erase(no_opacity.find("property float opacity\n"), 23);
  test::write_text(d / "noop.ply", ascii_ply(1, no_opacity, "0 0 1 0.1 0.2 0.3 -3 -3 -3 1 0 0 0\n"));
  expect_invalid(d / "noop.ply", "missing required property 'opacity'");
  std::string rest;
  for (int j = 0; j < 10; ++j) rest += "property float f_rest_" + std::to_string(j) + "\n";
  test::write_text(d / "rest10.ply", ascii_ply(0, std::string(kProps) + rest));
  expect_invalid(d / "rest10.ply", "10 f_rest properties");
  std::string gap;
  for (int j = 0; j < 9; ++j) gap += "property float f_rest_" + std::to_string(j == 4 ? 11 : j) + "\n";
  test::write_text(d / "gap.ply", ascii_ply(0, std::string(kProps) + gap));
  expect_invalid(d / "gap.ply", "not numbered");
}

TEST_CASE("counts larger than the file are refused before allocating", "[splat][ply][errors]") {
  test::TempDir d;
  // 10^12 vertices would need terabytes; the check must come first (no bad_alloc, no hang).
  std::string big = "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n" + std::string(kProps) +
                    "end_header\n" + std::string(56, '\0');
  test::write_text(d / "huge.ply", big);
  expect_invalid(d / "huge.ply", "declares 1000000000000 vertices");
  std::string huge_ascii = ascii_ply(1);
  const std::size_t at = huge_ascii.find("vertex 1") + 7;
  huge_ascii = huge_ascii.substr(0, at) + "99999999999" + huge_ascii.substr(at + 1);
  test::write_text(d / "hugeascii.ply", huge_ascii);
  expect_invalid(d / "hugeascii.ply", "declares 99999999999 vertices");
}

TEST_CASE("truncated and malformed data", "[splat][ply][errors]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 50;
  write_gaussians(d / "ok.ply", test::random_scene(o));
  const std::string bytes = test::read_bytes(d / "ok.ply");
  test::write_text(d / "trunc.ply", bytes.substr(0, bytes.size() - 7));
  expect_invalid(d / "trunc.ply", "truncated");
  test::write_text(d / "short_ascii.ply", ascii_ply(3, kProps, std::string(kRow) + kRow + "0 0 1\n"));
  expect_invalid(d / "short_ascii.ply", "truncated");
  test::write_text(d / "word.ply", ascii_ply(1, kProps, "0 0 one 0.1 0.2 0.3 0 -3 -3 -3 1 0 0 0\n"));
  expect_invalid(d / "word.ply", "malformed value for 'z'");
}

TEST_CASE("NaN/Inf values and zero quaternions: counted, rejected or dropped", "[splat][ply][errors]") {
  test::TempDir d;
  const std::string rows = std::string(kRow) + "nan 0 1 0.1 0.2 0.3 0 -3 -3 -3 1 0 0 0\n" + kRow +
                           "0 0 1 0.1 0.2 0.3 0 inf -3 -3 1 0 0 0\n" + "0 0 1 0.1 0.2 0.3 0 -3 -3 -3 0 0 0 0\n" +
                           "0 0 1 0.1 0.2 0.3 -inf -3 -3 -3 1 0 0 0\n";
  test::write_text(d / "nan.ply", ascii_ply(6, kProps, rows));
  expect_invalid(d / "nan.ply", "2 Gaussians have NaN/Inf values (first: vertex 1)");
  expect_invalid(d / "nan.ply", "1 have a zero quaternion (first: vertex 4)");
  CHECK_THROWS_AS(read_gaussians(d / "nan.ply"), InvalidValues);  // the tools add their own hint
  ReadOptions drop;
  drop.drop_invalid = true;
  const LoadedScene loaded = load_gaussians(d / "nan.ply", drop);
  const Gaussians& g = loaded.gaussians;
  const ReadStats& rep = loaded.stats;
  CHECK(rep.read == 6);
  CHECK(rep.dropped_nonfinite == 2);
  CHECK(rep.dropped_zero_quaternion == 1);
  REQUIRE(g.size() == 3);  // an opacity logit of −inf is opacity 0: kept
  CHECK(std::isinf(g.opacity_logits(2)));
}

TEST_CASE("a log-scale of −inf (a scale of 0) is accepted, renders and deforms like a flat Gaussian", "[splat][ply]") {
  test::TempDir d;
  // Row 1 flat along x, row 2 flat along every axis (a point); a log-scale of +inf stays refused.
  const std::string rows = std::string(kRow) + "0.1 0 1 0.1 0.2 0.3 2 -inf -3 -3 1 0 0 0\n" +
                           "-0.1 0 1 0.1 0.2 0.3 2 -inf -inf -inf 1 0 0 0\n";
  test::write_text(d / "flat.ply", ascii_ply(3, kProps, rows));
  const Gaussians g = read_gaussians(d / "flat.ply");
  REQUIRE(g.size() == 3);
  CHECK(g.log_scales(1, 0) == -std::numeric_limits<float>::infinity());
  CHECK(std::isfinite(g.log_scales(1, 1)));
  test::write_text(d / "huge.ply", ascii_ply(2, kProps, std::string(kRow) + "0 0 1 0.1 0.2 0.3 0 inf -3 -3 1 0 0 0\n"));
  expect_invalid(d / "huge.ply", "1 Gaussians have NaN/Inf values (first: vertex 1)");
  // Written and read back as it was; rendered by the fast path as by the reference, no NaN.
  write_gaussians(d / "again.ply", g);
  const Gaussians back = read_gaussians(d / "again.ply");
  CHECK(back.log_scales(2, 2) == -std::numeric_limits<float>::infinity());
  const Camera cam = test::front_camera(48, 40, 60);
  const RenderResult fast = render(g, cam), ref = render_reference(g, cam);
  for (float a : fast.alpha) REQUIRE(std::isfinite(a));
  CHECK(fast.alpha == ref.alpha);
  float most = 0;
  for (float a : fast.alpha) most = std::max(most, a);
  CHECK(most > 0.1f);  // the flat and the point Gaussians do show (the 0.3 px² dilation)
  // Moved by an affine map (as every deformation moves a Gaussian): nothing turns NaN, and the
  // point stays a point.
  Gaussians moved = g;
  const Eigen::Matrix3d J = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() *
                            Eigen::Vector3d(1.2, 0.9, 1.1).asDiagonal();
  for (Eigen::Index i = 0; i < moved.size(); ++i)
    CHECK(transport_gaussian(moved, i, moved.means.row(i).cast<double>().transpose(), J));
  CHECK(!moved.log_scales.array().isNaN().any());
  CHECK(moved.rotations.allFinite());
  CHECK(moved.log_scales.row(2).maxCoeff() < -20);
  const RenderResult after = render(moved, cam);
  for (float a : after.alpha) REQUIRE(std::isfinite(a));
  // Through a cage, with the exact Jacobian and the sampled one (whose offsets along an axis of
  // zero scale would be zero).
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 0.5), Eigen::Vector3d(1, 1, 1.5));
  Mesh target = cage;
  for (Eigen::Index v = 0; v < target.V.rows(); ++v) target.V(v, 0) += 0.2 * target.V(v, 1) * target.V(v, 2);
  for (JacobianMode mode : {JacobianMode::Exact, JacobianMode::Sampled}) {
    Gaussians bent = g;
    DeformOptions o;
    o.jacobian = mode;
    deform_gaussians(bent, cage, target, o);
    INFO("sampled " << (mode == JacobianMode::Sampled));
    CHECK(bent.means.allFinite());
    CHECK(bent.rotations.allFinite());
    CHECK(!bent.log_scales.array().isNaN().any());
    CHECK(bent.log_scales.row(2).maxCoeff() < -20);
  }
}

TEST_CASE("random corruption never crashes the reader", "[splat][ply][errors]") {
  test::TempDir d;
  test::RandomSceneOptions o;
  o.count = 20;
  o.sh_degree = 1;
  o.extras = true;
  WriteOptions ascii;
  ascii.format = PlyFormat::Ascii;
  const Gaussians g = test::random_scene(o);
  write_gaussians(d / "b.ply", g);
  write_gaussians(d / "a.ply", g, ascii);
  Rng rng(99);
  int rejected = 0, accepted = 0;
  for (const char* name : {"b.ply", "a.ply"}) {
    const std::string orig = test::read_bytes(d / name);
    for (int trial = 0; trial < 300; ++trial) {
      std::string s = orig;
      const int edits = 1 + static_cast<int>(rng.next() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t pos = rng.next() % s.size();
        switch (rng.next() % 3) {
          case 0:
            s[pos] = static_cast<char>(rng.next());
            break;
          case 1:
            s.erase(pos, 1 + rng.next() % 16);
            break;
          default:
            s.insert(pos, 1, static_cast<char>(rng.next()));
            break;
        }
      }
      test::write_text(d / "fuzz.ply", s);
      try {
        const Gaussians r = read_gaussians(d / "fuzz.ply");
        ++accepted;
        CHECK(r.means.allFinite());
      } catch (const InvalidInput&) {
        ++rejected;
      }
    }
  }
  CHECK(rejected > 0);
  CHECK(accepted + rejected == 600);
}

TEST_CASE("an empty scene reads as empty, with its properties", "[splat][ply]") {
  // (Found by fuzzing: the empty arrays' null data pointers were offset, undefined behaviour.)
  test::TempDir d;
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    INFO(format);
    test::write_text(
        d / "e.ply",
        std::string("ply\nformat ") + format +
            " 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
            "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\n"
            "property float scale_0\nproperty float scale_1\nproperty float scale_2\nproperty float rot_0\n"
            "property float rot_1\nproperty float rot_2\nproperty float rot_3\nproperty uchar label\nend_header\n");
    const Gaussians g = read_gaussians(d / "e.ply");
    CHECK(g.size() == 0);
    REQUIRE(g.extras.size() == 1);
    CHECK(g.extras[0].name == "label");
    CHECK(g.extras[0].values.empty());
  }
}
