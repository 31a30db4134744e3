// The splat ecosystem's formats: fixtures written by PlayCanvas splat-transform 2.7.1
// (tests/data/formats, made by make_fixtures.sh from source.ply) decoded to within each format's
// quantization of the source; our own compressed PLY and SPZ read back the same way; and, where
// node and splat-transform are installed (scripts/install-deps.sh --with-node-tools), our files
// decoded by splat-transform.
#include <sd/splat/scene_io.h>
#include <sd/splat/transport.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numeric>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {

fs::path fixtures() { return fs::path(SD_SOURCE_DIR) / "tests" / "data" / "formats"; }

// splat-transform from scripts/install-deps.sh --with-node-tools (or $SD_SPLAT_TRANSFORM).
fs::path splat_transform() {
  if (const char* e = std::getenv("SD_SPLAT_TRANSFORM")) return e;
  return fs::path(SD_SOURCE_DIR) / ".node-tools" / "node_modules" / ".bin" / "splat-transform";
}
bool have_splat_transform() {
  return fs::exists(splat_transform()) && std::system("node --version > /dev/null 2>&1") == 0;
}

// Largest differences between the source and a decoded scene, row r of `got` against Gaussian
// match[r] of `src`.
struct Errors {
  double position = 0, log_scale = 0, rotation_deg = 0, opacity = 0, colour = 0, sh_band1 = 0, sh_rest = 0;
};
Errors compare(const Gaussians& src, const Gaussians& got, const std::vector<Eigen::Index>& match) {
  Errors e;
  REQUIRE(got.size() == src.size());
  for (Eigen::Index r = 0; r < got.size(); ++r) {
    const Eigen::Index i = match[static_cast<std::size_t>(r)];
    e.position = std::max<double>(e.position, (src.means.row(i) - got.means.row(r)).cwiseAbs().maxCoeff());
    e.log_scale = std::max<double>(e.log_scale, (src.log_scales.row(i) - got.log_scales.row(r)).cwiseAbs().maxCoeff());
    const double dot = std::abs(
        src.rotations.row(i).normalized().cast<double>().dot(got.rotations.row(r).normalized().cast<double>()));
    e.rotation_deg = std::max(e.rotation_deg, 2 * std::acos(std::min(1.0, dot)) * 180 / M_PI);
    e.opacity = std::max<double>(e.opacity, std::abs(sigmoid(src.opacity_logits(i)) - sigmoid(got.opacity_logits(r))));
    for (int c = 0; c < 3; ++c) e.colour = std::max<double>(e.colour, kShC0 * std::abs(src.sh(i, c) - got.sh(r, c)));
    for (int j = 3; j < std::min(src.sh.cols(), got.sh.cols()); ++j)
      (j < 12 ? e.sh_band1 : e.sh_rest) =
          std::max<double>(j < 12 ? e.sh_band1 : e.sh_rest, std::abs(src.sh(i, j) - got.sh(r, j)));
  }
  return e;
}

// For formats that reorder: each decoded Gaussian's source, by the nearest source in position,
// base colour and opacity (all quantized far more finely than the generator spreads them), and
// checked to be a one-to-one match.
std::vector<Eigen::Index> match_rows(const Gaussians& src, const Gaussians& got) {
  std::vector<Eigen::Index> m(static_cast<std::size_t>(got.size()));
  std::vector<int> used(static_cast<std::size_t>(src.size()), 0);
  for (Eigen::Index r = 0; r < got.size(); ++r) {
    double best = INFINITY;
    for (Eigen::Index i = 0; i < src.size(); ++i) {
      double d = (src.means.row(i) - got.means.row(r)).squaredNorm();
      for (int c = 0; c < 3; ++c) d += std::pow(kShC0 * (src.sh(i, c) - got.sh(r, c)), 2);
      d += std::pow(sigmoid(src.opacity_logits(i)) - sigmoid(got.opacity_logits(r)), 2);
      if (d < best) best = d, m[static_cast<std::size_t>(r)] = i;
    }
    ++used[static_cast<std::size_t>(m[static_cast<std::size_t>(r)])];
  }
  CHECK(std::all_of(used.begin(), used.end(), [](int u) { return u == 1; }));
  return m;
}

std::vector<Eigen::Index> identity(Eigen::Index n) {
  std::vector<Eigen::Index> v(static_cast<std::size_t>(n));
  std::iota(v.begin(), v.end(), Eigen::Index{0});
  return v;
}

// The source's value ranges (for the quantization bounds of range-relative formats).
struct Ranges {
  double position = 0, log_scale = 0, colour = 0;
};
Ranges ranges(const Gaussians& g) {
  Ranges r;
  for (int a = 0; a < 3; ++a) {
    r.position = std::max<double>(r.position, g.means.col(a).maxCoeff() - g.means.col(a).minCoeff());
    r.log_scale = std::max<double>(r.log_scale, g.log_scales.col(a).maxCoeff() - g.log_scales.col(a).minCoeff());
    r.colour = std::max<double>(r.colour, kShC0 * (g.sh.col(a).maxCoeff() - g.sh.col(a).minCoeff()));
  }
  return r;
}

// Compressed PLY: 11/10/11 bits within a chunk's bounds (at most the scene's range), 10-bit
// smallest-three rotations, 8-bit colour within the chunk's range, opacity and SH (f/8 + 0.5 in
// 256 steps, truncated).
void check_compressed_ply_bounds(const Errors& e, const Ranges& r, bool sh) {
  CHECK(e.position <= r.position / 1023 / 2 + 1e-6);
  CHECK(e.log_scale <= r.log_scale / 1023 / 2 + 1e-6);
  CHECK(e.rotation_deg < 0.25);  // each component within √2/1023/2
  CHECK(e.colour <= r.colour / 255 / 2 + 1e-6);
  CHECK(e.opacity <= 0.5 / 255 + 1e-6);
  if (sh) CHECK(e.sh_band1 <= 8.0 / 256 + 1e-6);
  if (sh) CHECK(e.sh_rest <= 8.0 / 256 + 1e-6);
}

// SPZ: positions in 1/4096 steps, log-scale in 1/16, colour f_dc in 1/(255·0.15), 8-bit opacity,
// 9-bit smallest-three rotations (8-bit first-three in version 2), SH in 1/128 steps bucketed by 8
// (band 1) and 16 (bands 2–3).
void check_spz_bounds(const Errors& e, int version) {
  CHECK(e.position <= 0.5 / 4096 + 1e-6);
  CHECK(e.log_scale <= 0.5 / 16 + 1e-6);
  CHECK(e.colour <= kShC0 * 0.5 / (255 * 0.15) + 1e-6);
  CHECK(e.opacity <= 0.5 / 255 + 1e-6);
  // Version 2 stores x y z in 8 bits and recovers w = √(1 − |xyz|²), ill-conditioned for small w:
  // degrees off for the Gaussians turned by nearly π (the reason version 3 replaced it).
  CHECK(e.rotation_deg < (version >= 3 ? 0.25 : 10.0));
  CHECK(e.sh_band1 <= 4.5 / 128 + 1e-6);
  CHECK(e.sh_rest <= 8.5 / 128 + 1e-6);
}

}  // namespace

TEST_CASE("splat-transform's compressed PLY decodes to within its quantization of the source", "[splat][formats]") {
  const Gaussians src = read_gaussians(fixtures() / "source.ply");
  REQUIRE(src.size() == 520);
  REQUIRE(src.sh_degree == 3);
  const Gaussians got = read_gaussians(fixtures() / "source.compressed.ply");
  REQUIRE(got.sh_degree == 3);
  const Errors e = compare(src, got, match_rows(src, got));
  check_compressed_ply_bounds(e, ranges(src), true);
  CHECK(e.position > 0);  // it is quantized: equality would mean the test reads the source
  const Gaussians sh0 = read_gaussians(fixtures() / "source.sh0.compressed.ply");
  CHECK(sh0.sh_degree == 0);
  check_compressed_ply_bounds(compare(src, sh0, match_rows(src, sh0)), ranges(src), false);
}

TEST_CASE("splat-transform's SPZ (versions 3 and 4) decodes to within its quantization, order kept",
          "[splat][formats]") {
  const Gaussians src = read_gaussians(fixtures() / "source.ply");
  for (const char* name : {"source.v3.spz", "source.v4.spz"}) {
    INFO(name);
    const Gaussians got = read_gaussians(fixtures() / name);
    REQUIRE(got.sh_degree == 3);
    const Errors e = compare(src, got, identity(src.size()));
    check_spz_bounds(e, 3);
    CHECK(e.position > 0);
  }
  const Gaussians sh0 = read_gaussians(fixtures() / "source.sh0.v3.spz");
  CHECK(sh0.sh_degree == 0);
  check_spz_bounds(compare(src, sh0, identity(src.size())), 3);
}

TEST_CASE("splat-transform's SOG, bundled and unbundled, decodes to within its codebooks", "[splat][formats]") {
  const Gaussians src = read_gaussians(fixtures() / "source.ply");
  const Ranges r = ranges(src);
  for (const fs::path& p : {fixtures() / "source.sog", fixtures() / "unbundled" / "meta.json"}) {
    INFO(p);
    const Gaussians got = read_gaussians(p);
    REQUIRE(got.sh_degree == 3);
    const std::vector<Eigen::Index> m = match_rows(src, got);
    const Errors e = compare(src, got, m);
    // Means: 16 bits of sign(x)·ln(1 + |x|), so the step grows with e^|v|.
    CHECK(e.position <= std::exp(std::log1p(r.position)) * std::log1p(r.position) / 65535 + 1e-5);
    // 8-bit smallest three: each component within 1/255/√2, the largest recovered from them
    // (splat-transform's own round trip of bulba: 1.7°).
    CHECK(e.rotation_deg < 2.0);
    CHECK(e.opacity <= 1.0 / 255 + 1e-6);
    // Scales, colours and SH go through 256-entry codebooks fitted to the data: within a
    // codebook step of the source's range, far finer than any two generated values differ.
    CHECK(e.log_scale <= r.log_scale / 255 * 2);
    CHECK(e.colour <= r.colour / 255 * 2);
    // SH bands 1–3: a palette of 512 entries for 520 Gaussians, so at most 2 × 8 Gaussians share
    // an entry with another; every other one is within two codebook steps.
    int off = 0;
    for (Eigen::Index r = 0; r < got.size(); ++r)
      off += (src.sh.row(m[static_cast<std::size_t>(r)]).tail(45) - got.sh.row(r).tail(45)).cwiseAbs().maxCoeff() >
             0.7 / 255 * 2;
    CHECK(off <= 16);
    CHECK(e.position > 0);
  }
}

TEST_CASE("our compressed PLY and SPZ read back within the formats' quantization", "[splat][formats]") {
  test::TempDir d;
  Gaussians src = read_gaussians(fixtures() / "source.ply");
  src.comments = {"SplatRenderMode: mip", "made by a test"};
  const Ranges r = ranges(src);
  {
    const WriteSummary s = write_gaussians(d / "out.compressed.ply", src);
    CHECK(s.format == "compressed-ply");
    CHECK(s.lossy);
    CHECK(s.reordered);
    const Gaussians got = read_gaussians(d / "out.compressed.ply");
    CHECK(got.comments == src.comments);  // comments (the mip flag) survive
    const Errors e = compare(src, got, match_rows(src, got));
    check_compressed_ply_bounds(e, r, true);
    // The summary measured the same losses.
    CHECK(s.position == Approx(e.position).margin(1e-7));
    CHECK(s.rotation_deg == Approx(e.rotation_deg).margin(5e-3));  // acos near 1: float vs double
    CHECK(s.sh_rest == Approx(std::max(e.sh_band1, e.sh_rest)).margin(1e-6));
    CHECK(s.position_relative > 0);
    CHECK(s.describe().find("compressed-ply") != std::string::npos);
    CHECK(fs::file_size(d / "out.compressed.ply") < fs::file_size(fixtures() / "source.ply") / 2);
  }
  for (int version : {2, 3, 4}) {
    INFO("SPZ version " << version);
    WriteOptions o;
    o.spz_version = version;
    const WriteSummary s = write_gaussians(d / "out.spz", src, o);
    CHECK(s.format == "spz");
    CHECK(!s.reordered);
    const Gaussians got = read_gaussians(d / "out.spz");
    CHECK(marked_mip_splatting(got));  // the antialiased flag
    const Errors e = compare(src, got, identity(src.size()));
    check_spz_bounds(e, version);
    CHECK(s.position == Approx(e.position).margin(1e-7));
    REQUIRE(!s.dropped.empty());
    CHECK(s.dropped[0].find("comments") != std::string::npos);
  }
  // Without the mip comment the flag is clear.
  src.comments.clear();
  write_gaussians(d / "plain.spz", src);
  CHECK(!marked_mip_splatting(read_gaussians(d / "plain.spz")));
}

TEST_CASE("SPZ's RUB-to-PLY sign table is the SH rotation by pi about x", "[splat][formats]") {
  // spz.cpp flips y and z (RUB on disk, RDF in PLY): each SH coefficient changes sign with its
  // basis function's parity in y and z. That table must be the general SH rotation by
  // diag(1, −1, −1); the fixtures above check it against splat-transform's files.
  const ShRotation flip = sh_rotation(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix(), 3);
  const double table[15] = {-1, -1, 1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1, 1};
  CHECK(flip.band1.isApprox(Eigen::Vector3d(table).asDiagonal().toDenseMatrix(), 1e-9));
  Eigen::Matrix<double, 5, 5> d2 = Eigen::Matrix<double, 5, 1>(table + 3).asDiagonal();
  Eigen::Matrix<double, 7, 7> d3 = Eigen::Matrix<double, 7, 1>(table + 8).asDiagonal();
  CHECK((flip.band2 - d2).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((flip.band3 - d3).cwiseAbs().maxCoeff() < 1e-6);
}

TEST_CASE("malformed compressed PLY, SPZ and SOG files are refused with one-line errors", "[splat][formats][errors]") {
  test::TempDir d;
  auto expect = [](const fs::path& p, const std::string& says) {
    INFO(p << " should say: " << says);
    CHECK_THROWS_WITH(read_gaussians(p), Catch::Contains(p.string()) && Catch::Contains(says));
  };
  const std::string cply = test::read_bytes(fixtures() / "source.compressed.ply");
  test::write_text(d / "cut.compressed.ply", cply.substr(0, cply.size() - 100));
  expect(d / "cut.compressed.ply", "truncated");
  test::write_text(d / "chunk.ply",
                   "ply\nformat binary_little_endian 1.0\nelement chunk 1\nproperty float min_x\n"
                   "element vertex 1\nproperty uint packed_position\nend_header\n");
  expect(d / "chunk.ply", "compressed PLY chunk element lacks 'min_y'");
  {  // the chunk count must match the Gaussians
    std::string bad = cply;
    const std::size_t at = bad.find("element chunk 3");
    REQUIRE(at != std::string::npos);
    bad[at + 14] = '2';
    test::write_text(d / "chunks.ply", bad);
    expect(d / "chunks.ply", "2 chunks for 520 Gaussians");
  }

  const std::string spz3 = test::read_bytes(fixtures() / "source.v3.spz");
  test::write_text(d / "cut.spz", spz3.substr(0, spz3.size() / 2));
  expect(d / "cut.spz", "corrupt or truncated");
  test::write_text(d / "junk.spz", std::string("\x1f\x8b\x08\x00", 4) + std::string(40, 'x'));
  expect(d / "junk.spz", "SPZ gzip stream");
  const std::string spz4 = test::read_bytes(fixtures() / "source.v4.spz");
  {  // a v4 header claiming four billion Gaussians is refused before anything is allocated
    std::string bad = spz4;
    bad[8] = bad[9] = bad[10] = bad[11] = '\xff';
    test::write_text(d / "huge.spz", bad);
    expect(d / "huge.spz", "more than");
    bad = spz4;
    bad[4] = 9;
    test::write_text(d / "v9.spz", bad);
    expect(d / "v9.spz", "SPZ version 9 is not read");
    test::write_text(d / "cut4.spz", spz4.substr(0, spz4.size() - 10));
    expect(d / "cut4.spz", "runs past the end");
    bad = spz4;
    bad[bad.size() - 20] ^= 0x55;
    test::write_text(d / "flip4.spz", bad);
    CHECK_THROWS_AS(read_gaussians(d / "flip4.spz"), InvalidInput);
  }

  test::write_text(d / "junk.sog", std::string("PK\x03\x04", 4) + "xxxx");
  expect(d / "junk.sog", "not a readable SOG zip");
  fs::create_directories(d / "u");
  test::write_text(d / "u" / "meta.json", "{\"version\": 2}");
  expect(d / "u" / "meta.json", "lacks a Gaussian count");
  test::write_text(d / "u" / "meta.json", "{\"means\": {}}");
  expect(d / "u" / "meta.json", "SOG version 1");
  std::string meta = test::read_bytes(fixtures() / "unbundled" / "meta.json");
  test::write_text(d / "u" / "meta.json", meta);  // its images are not beside it
  CHECK_THROWS_WITH(read_gaussians(d / "u" / "meta.json"), Catch::Contains("means_l.webp"));
  for (const char* f : {"means_l.webp", "means_u.webp", "quats.webp", "scales.webp", "sh0.webp", "shN_centroids.webp",
                        "shN_labels.webp"})
    fs::copy_file(fixtures() / "unbundled" / f, d / "u" / f);
  {  // more Gaussians than the images hold
    const std::size_t at = meta.find("\"count\":520");
    REQUIRE(at != std::string::npos);
    std::string bad = meta;
    bad.replace(at, 11, "\"count\":5200");
    test::write_text(d / "u" / "meta.json", bad);
    expect(d / "u" / "meta.json", "pixels for 5200 entries");
  }
  test::write_text(d / "u" / "meta.json", meta);
  CHECK(read_gaussians(d / "u" / "meta.json").size() == 520);
  test::write_text(d / "u" / "quats.webp", "RIFFxxxxWEBPjunk");
  expect(d / "u" / "meta.json", "quats.webp' is not a WebP image");
  // SOG is not written; the error says how to make one.
  Rng rng(1);
  CHECK_THROWS_WITH(write_gaussians(d / "x.sog", test::random_gaussians(4, 0, rng)),
                    Catch::Contains("splat-transform x.ply x.sog"));
}

TEST_CASE("splat-transform decodes our compressed PLY and SPZ to within quantization", "[splat][formats][node][peer]") {
  if (!have_splat_transform())
    return test::skip("splat-transform not installed (scripts/install-deps.sh --with-node-tools)");
  test::TempDir d;
  const Gaussians src = read_gaussians(fixtures() / "source.ply");
  write_gaussians(d / "ours.compressed.ply", src);
  WriteOptions v4;
  v4.spz_version = 4;
  write_gaussians(d / "ours3.spz", src);
  write_gaussians(d / "ours4.spz", src, v4);
  for (const char* name : {"ours.compressed.ply", "ours3.spz", "ours4.spz"}) {
    INFO(name);
    const fs::path out = d / (std::string(name) + ".back.ply");
    const std::string cmd = splat_transform().string() + " -q -w " + (d / name).string() + " " + out.string() + " > " +
                            (d / "log.txt").string() + " 2>&1";
    const int rc = std::system(cmd.c_str());
    INFO(test::read_bytes(d / "log.txt"));
    REQUIRE(rc == 0);
    const Gaussians got = read_gaussians(out);
    REQUIRE(got.sh_degree == 3);
    if (std::string(name).find("spz") != std::string::npos)
      check_spz_bounds(compare(src, got, identity(src.size())), 3);
    else
      check_compressed_ply_bounds(compare(src, got, match_rows(src, got)), ranges(src), true);
  }
}
