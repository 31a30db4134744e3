// Cage bindings: stored coordinates against direct evaluation, chunks, and the saved format's checks.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/rng.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
Eigen::MatrixX3d points(int n, Rng& rng) {
  Eigen::MatrixX3d P(n, 3);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
    // Mostly inside (radius ≤ 0.9), every tenth outside (radius 1.4).
    P.row(i) = ((i % 10 == 9 ? 1.4 : 0.9 * std::cbrt(rng.uniform())) * d.normalized()).transpose();
  }
  return P;
}
// A smooth non-affine edit: twist about y plus a bulge.
Eigen::MatrixX3d twisted(const Eigen::MatrixX3d& V) {
  Eigen::MatrixX3d T = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const double a = 0.6 * V(i, 1), c = std::cos(a), s = std::sin(a);
    T(i, 0) = c * V(i, 0) - s * V(i, 2);
    T(i, 2) = s * V(i, 0) + c * V(i, 2);
    T(i, 1) = V(i, 1) * (1 + 0.2 * V(i, 0) * V(i, 0));
  }
  return T;
}
}  // namespace

TEST_CASE("a dense binding reproduces the cage map and its Jacobian", "[core][binding]") {
  Rng rng(4);
  const Mesh cage = test::sphere_cage(0.3);
  const MvcEvaluator mvc(cage);
  const Eigen::MatrixX3d P = points(300, rng);
  const CageBinding b = CageBinding::bind(mvc, P);
  const Eigen::MatrixX3d target = twisted(cage.V), delta = target - cage.V;
  MvcEvaluator::Scratch s;
  std::vector<double> w(mvc.vertices());
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d x = P.row(i).transpose();
    Eigen::Vector3d y;
    Eigen::Matrix3d J;
    b.map(i, x, delta, y, &J);
    const double inside = mvc.evaluate(x, w.data(), nullptr, s, true);
    CHECK(b.inside(i) == static_cast<float>(inside));
    const Eigen::Vector3d direct = target.transpose() * Eigen::Map<const Eigen::VectorXd>(w.data(), mvc.vertices());
    CHECK((y - direct).norm() < 1e-6);  // float storage of the displacement weights
    CHECK((J - mvc_jacobian(mvc, target, x)).cwiseAbs().maxCoeff() < 1e-5);
  }
  // An unchanged cage leaves every point exactly where it is, Jacobian exactly I.
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    Eigen::Vector3d y;
    Eigen::Matrix3d J;
    b.map(i, P.row(i).transpose(), Eigen::MatrixX3d::Zero(cage.V.rows(), 3), y, &J);
    CHECK(y == P.row(i).transpose());
    CHECK(J == Eigen::Matrix3d::Identity());
  }
}

TEST_CASE("bindings are chunked to a memory limit and saved chunk by chunk", "[core][binding]") {
  Rng rng(6);
  const Mesh cage = test::sphere_cage(0.3);
  const MvcEvaluator mvc(cage);
  const Eigen::MatrixX3d P = points(1000, rng);
  const std::size_t nv = static_cast<std::size_t>(cage.V.rows());
  CHECK(CageBinding::bytes_per_point(nv) == 16 * nv + 4);
  const std::size_t chunk = CageBinding::chunk_points(300 * CageBinding::bytes_per_point(nv) + 7, nv);
  CHECK(chunk == 300);
  CHECK(CageBinding::chunk_points(10, nv) == 1);
  const CageBinding whole = CageBinding::bind(mvc, P);
  CHECK(whole.bytes() == 1000 * CageBinding::bytes_per_point(nv));
  const fs::path dir = fs::temp_directory_path() / "sd_test_binding_chunks";
  fs::create_directories(dir);
  const fs::path file = dir / "scene.bind";
  const BindingKey key{1000, nv, 11, cage_fingerprint(cage)};
  {
    BindingWriter w(file, key);
    for (std::size_t first = 0; first < 1000; first += chunk) {
      const std::size_t count = std::min<std::size_t>(chunk, 1000 - first);
      w.append(
          CageBinding::bind(mvc, P.middleRows(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(count))));
      CHECK(!fs::exists(file));  // nothing appears before commit
    }
    w.commit();
  }
  BindingReader r(file, key);
  const Eigen::MatrixX3d delta = twisted(cage.V) - cage.V;
  for (std::size_t first : {0, 250, 900}) {
    const CageBinding part = r.read(first, 100);
    for (Eigen::Index t = 0; t < 100; ++t) {
      const Eigen::Index i = static_cast<Eigen::Index>(first) + t;
      Eigen::Vector3d y1, y2;
      Eigen::Matrix3d J1, J2;
      whole.map(i, P.row(i).transpose(), delta, y1, &J1);
      part.map(t, P.row(i).transpose(), delta, y2, &J2);
      CHECK(y1 == y2);
      CHECK(J1 == J2);
      CHECK(whole.inside(i) == part.inside(t));
    }
  }
  // A writer that is not committed leaves nothing behind.
  {
    BindingWriter w(dir / "abandoned.bind", key);
    w.append(CageBinding::bind(mvc, P.topRows(10)));
  }
  CHECK(!fs::exists(dir / "abandoned.bind"));
  fs::remove_all(dir);
}

TEST_CASE("a saved binding refuses what it was not made for and damaged files", "[core][binding][errors]") {
  Rng rng(7);
  const Mesh cage = test::sphere_cage(0.3);
  const MvcEvaluator mvc(cage);
  const Eigen::MatrixX3d P = points(50, rng);
  const std::size_t nv = static_cast<std::size_t>(cage.V.rows());
  const BindingKey key{50, nv, fingerprint(P.data(), sizeof(double) * static_cast<std::size_t>(P.size())),
                       cage_fingerprint(cage)};
  const fs::path dir = fs::temp_directory_path() / "sd_test_binding";
  fs::create_directories(dir);
  const fs::path file = dir / "scene.bind";
  {
    BindingWriter w(file, key);
    w.append(CageBinding::bind(mvc, P));
    w.commit();
  }
  CHECK_NOTHROW(BindingReader(file, key));
  BindingKey other = key;
  other.points_fingerprint += 1;
  CHECK_THROWS_WITH(BindingReader(file, other), Catch::Contains("scene.bind") && Catch::Contains("other points"));
  other = key;
  other.points = 51;
  CHECK_THROWS_WITH(BindingReader(file, other), Catch::Contains("other points"));
  other = key;
  other.cage_fingerprint += 1;
  CHECK_THROWS_WITH(BindingReader(file, other), Catch::Contains("another rest cage"));
  const std::string bytes = read_text_file(file);
  write_file_atomic(dir / "short.bind", bytes.substr(0, bytes.size() - 7));
  CHECK_THROWS_WITH(BindingReader(dir / "short.bind"), Catch::Contains("truncated or corrupt"));
  std::string bad = bytes;
  bad[0] = 'X';
  write_file_atomic(dir / "magic.bind", bad);
  CHECK_THROWS_WITH(BindingReader(dir / "magic.bind"), Catch::Contains("wrong magic"));
  bad = bytes;
  bad[8] = 9;  // version
  write_file_atomic(dir / "version.bind", bad);
  CHECK_THROWS_WITH(BindingReader(dir / "version.bind"), Catch::Contains("version 9"));
  bad = bytes;
  bad[16] = '\xff', bad[20] = '\x7f';  // a huge point count: refused before any allocation
  write_file_atomic(dir / "count.bind", bad);
  CHECK_THROWS_WITH(BindingReader(dir / "count.bind"), Catch::Contains("corrupt"));
  write_file_atomic(dir / "tiny.bind", "SDC");
  CHECK_THROWS_WITH(BindingReader(dir / "tiny.bind"), Catch::Contains("too short"));
  // A flipped bit in a field no size check sees (a fingerprint), and in the coordinates.
  bad = bytes;
  bad[40] = static_cast<char>(bad[40] ^ 1);
  write_file_atomic(dir / "header.bind", bad);
  CHECK_THROWS_WITH(BindingReader(dir / "header.bind"),
                    Catch::Contains("header.bind: corrupt binding cache: the header fails its checksum"));
  bad = bytes;
  bad[64 + 1001] = static_cast<char>(bad[64 + 1001] ^ 4);
  write_file_atomic(dir / "data.bind", bad);
  BindingReader flipped(dir / "data.bind");  // the data is checked as it is read
  CHECK_THROWS_WITH(flipped.read(0, 50),
                    Catch::Contains("data.bind: corrupt binding cache: block 0 of 1 fails its checksum"));
  fs::remove_all(dir);
}

TEST_CASE("a binding cache larger than a checksum block is checked block by block as it is read",
          "[core][binding][errors]") {
  Rng rng(9);
  const Mesh cage = test::sphere_cage(0.3);
  const MvcEvaluator mvc(cage);
  const std::size_t nv = static_cast<std::size_t>(cage.V.rows());
  // Enough points for three 4 MiB blocks, written in chunks that straddle the block boundaries.
  const std::size_t n = 2 * (4u << 20) / CageBinding::bytes_per_point(nv) + 100;
  const Eigen::MatrixX3d P = points(static_cast<int>(n), rng);
  const test::TempDir dir;
  const fs::path file = dir / "big.bind";
  const CageBinding whole = CageBinding::bind(mvc, P);
  {
    BindingWriter w(file, {n, nv, 0, 0});
    for (std::size_t first = 0; first < n; first += 777) {
      const std::size_t count = std::min<std::size_t>(777, n - first);
      w.append(
          CageBinding::bind(mvc, P.middleRows(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(count))));
    }
    w.commit();
  }
  {
    // Read back whole and written again in one piece: the same file byte for byte (the chunked
    // writer's checksums are the one-piece writer's), and the same as binding everything at once.
    BindingReader r(file);
    const CageBinding back = r.read(0, n);
    BindingWriter w(dir / "again.bind", {n, nv, 0, 0});
    w.append(back);
    w.commit();
    BindingWriter w2(dir / "whole.bind", {n, nv, 0, 0});
    w2.append(whole);
    w2.commit();
  }
  CHECK(read_text_file(dir / "again.bind") == read_text_file(file));
  CHECK(read_text_file(dir / "whole.bind") == read_text_file(file));
  // A flipped bit in the last block: the first points still read, the last ones are refused.
  std::string bytes = read_text_file(file);
  const std::size_t at = 64 + 2 * (4u << 20) + 5;
  bytes[at] = static_cast<char>(bytes[at] ^ 0x20);
  write_file_atomic(dir / "flipped.bind", bytes);
  BindingReader r(dir / "flipped.bind");
  CHECK_NOTHROW(r.read(0, 100));
  CHECK_THROWS_WITH(r.read(n - 50, 50), Catch::Contains("block 2 of 3 fails its checksum"));
}
