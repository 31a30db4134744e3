#include <sd/core/error.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/mesh.h>

#include <algorithm>
#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

TEST_CASE("OBJ read: polygons, relative indices, Blender records; write round trip", "[core][mesh]") {
  test::TempDir dir;
  test::write_text(dir / "q.obj",
                   "# Blender\no Cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\ns off\n"
                   "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -2 -1\n");
  const Mesh m = read_obj(dir / "q.obj");
  REQUIRE(m.V.rows() == 4);
  REQUIRE(m.F.rows() == 3);
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(m.F.row(2) == Eigen::RowVector3i(0, 2, 3));
  write_obj(dir / "out.obj", m);
  const Mesh r = read_obj(dir / "out.obj");
  CHECK(r.V == m.V);
  CHECK(r.F == m.F);
}

TEST_CASE("OBJ errors name file and line", "[core][mesh]") {
  test::TempDir dir;
  test::write_text(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
  try {
    read_obj(dir / "bad.obj");
    FAIL("no exception");
  } catch (const InvalidInput& e) {
    CHECK(std::string(e.what()).find("bad.obj:3") != std::string::npos);
    CHECK(std::string(e.what()).find("vertex 7 of 2") != std::string::npos);
  }
  test::write_text(dir / "bad2.obj", "v 0 0\n");
  CHECK_THROWS_AS(read_obj(dir / "bad2.obj"), InvalidInput);
}

TEST_CASE("mesh_edges lists each edge once, low index first, in order", "[core][mesh]") {
  const Mesh box = box_mesh(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
  const auto edges = mesh_edges(box);
  CHECK(edges.size() == 18);  // 12 sides and 6 face diagonals of a triangulated box
  for (std::size_t k = 0; k < edges.size(); ++k) {
    CHECK(edges[k].first < edges[k].second);
    if (k) CHECK(edges[k - 1] < edges[k]);  // sorted and unique
  }
  // Every face edge is listed.
  for (Eigen::Index f = 0; f < box.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = box.F(f, k), b = box.F(f, (k + 1) % 3);
      CHECK(std::binary_search(edges.begin(), edges.end(), std::make_pair(std::min(a, b), std::max(a, b))));
    }
}
