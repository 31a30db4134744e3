#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>

#include <catch2/catch.hpp>
#include <limits>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

TEST_CASE("mesh formats round trip", "[core][mesh]") {
  test::TempDir d;
  const Mesh m = test::sphere_mesh(0.7, 0.1, 1.0);
  for (const char* ext : {".obj", ".off", ".ply"}) {
    write_mesh(d / (std::string("m") + ext), m);
    const Mesh r = read_mesh(d / (std::string("m") + ext));
    CHECK(r.V == m.V);  // exact: 17 significant digits in text, doubles in binary PLY
    CHECK(r.F == m.F);
  }
  write_mesh(d / "m.stl", m);
  const Mesh s = read_mesh(d / "m.stl");
  CHECK(s.F.rows() == m.F.rows());
  CHECK(s.V.rows() == m.V.rows());  // corners merged back into shared vertices
  CHECK(check_mesh(s).is_closed_outward_manifold());
  CHECK((s.V.colwise().maxCoeff() - m.V.colwise().maxCoeff()).norm() < 1e-6);
}

TEST_CASE("ASCII STL, ASCII PLY with extra properties, OFF with comments and polygons", "[core][mesh]") {
  test::TempDir d;
  test::write_text(
      d / "t.stl",
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
  const Mesh t = read_mesh(d / "t.stl");
  CHECK(t.V.rows() == 4);
  CHECK(t.F.rows() == 2);
  test::write_text(
      d / "p.ply",
      "ply\nformat ascii 1.0\ncomment x\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 7\n4 0 1 2 3\n");
  const Mesh p = read_mesh(d / "p.ply");
  CHECK(p.V.rows() == 4);
  CHECK(p.F.rows() == 2);
  CHECK(p.V(2, 1) == 1.0);
  test::write_text(d / "q.off", "OFF\n# a quad\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n");
  const Mesh q = read_mesh(d / "q.off");
  CHECK(q.F.rows() == 2);
  CHECK(q.F.row(1) == Eigen::RowVector3i(0, 2, 3));
}

TEST_CASE("malformed mesh files give clear errors", "[core][mesh][errors]") {
  test::TempDir d;
  test::write_text(d / "a.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n");
  CHECK_THROWS_WITH(read_mesh(d / "a.off"),
                    Catch::Contains("a.off") && Catch::Contains("face 0 references vertex 5 of 3"));
  test::write_text(d / "b.off", "OFF\n100000000 1 0\n0 0 0\n");
  CHECK_THROWS_WITH(read_mesh(d / "b.off"), Catch::Contains("more than the file holds"));
  test::write_text(d / "c.off", "OFF\n3 1 0\n0 0 0\n1 0\n");
  CHECK_THROWS_AS(read_mesh(d / "c.off"), InvalidInput);
  test::write_text(d / "d.stl", std::string(84, '\0') + "xx");
  CHECK_THROWS_AS(read_mesh(d / "d.stl"), InvalidInput);
  test::write_text(d / "e.ply",
                   "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
                   "property float y\nproperty float z\nend_header\n");
  CHECK_THROWS_WITH(read_mesh(d / "e.ply"), Catch::Contains("more than the file holds"));
  // Face indices stored as floats: a fraction or a value beyond any integer is refused (found by
  // fuzzing: 1e253 went into a cast to long).
  for (const char* index : {"2.5", "1e253", "nan"}) {
    INFO(index);
    test::write_text(
        d / "h.ply",
        std::string(
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar double vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 ") +
            index + "\n");
    CHECK_THROWS_WITH(read_mesh(d / "h.ply"), Catch::Contains("h.ply") && Catch::Contains("not a vertex index"));
  }
  test::write_text(d / "f.xyz", "1 2 3\n");
  CHECK_THROWS_WITH(read_mesh(d / "f.xyz"), Catch::Contains("unknown mesh extension"));
  test::write_text(d / "g.obj", "");
  CHECK(read_mesh(d / "g.obj").F.rows() == 0);
  CHECK_THROWS_AS(read_mesh(d / "missing.obj"), IoError);
}

TEST_CASE("a cut-off ASCII STL and non-finite coordinates are refused, in every format", "[core][mesh][errors]") {
  test::TempDir d;
  const std::string facet1 =
      "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n";
  const std::string facet2 =
      "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\n";
  // Cut mid-facet, cut between facets (no endsolid), and whole: only the whole file is read.
  test::write_text(d / "mid.stl",
                   "solid t\n" + facet1 + "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n");
  CHECK_THROWS_WITH(read_mesh(d / "mid.stl"), Catch::Contains("mid.stl") && Catch::Contains("cut off inside facet 1"));
  test::write_text(d / "between.stl", "solid t\n" + facet1);
  CHECK_THROWS_WITH(read_mesh(d / "between.stl"), Catch::Contains("no 'endsolid'") && Catch::Contains("after facet 1"));
  test::write_text(d / "whole.stl", "solid t\n" + facet1 + facet2 + "endsolid t\n");
  CHECK(read_mesh(d / "whole.stl").F.rows() == 2);
  // NaN or infinity in any vertex, in each format, names the file and the vertex.
  test::write_text(d / "n.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n");
  CHECK_THROWS_WITH(read_mesh(d / "n.obj"), Catch::Contains("n.obj: non-finite vertex coordinates (vertex 2)"));
  test::write_text(d / "n.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n");
  CHECK_THROWS_WITH(read_mesh(d / "n.off"), Catch::Contains("n.off: non-finite vertex coordinates (vertex 1)"));
  test::write_text(
      d / "n.ply",
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 -inf\n3 0 1 2\n");
  CHECK_THROWS_WITH(read_mesh(d / "n.ply"), Catch::Contains("n.ply: non-finite vertex coordinates (vertex 2)"));
  test::write_text(d / "n.stl",
                   "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\nvertex 0 1 "
                   "0\nendloop\nendfacet\nendsolid\n");
  CHECK_THROWS_WITH(read_mesh(d / "n.stl"), Catch::Contains("n.stl: non-finite vertex coordinates"));
  // Nor is such a mesh ever written.
  Mesh m;
  m.V.resize(3, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, std::numeric_limits<double>::quiet_NaN(), 0;
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  CHECK_THROWS_WITH(write_mesh(d / "out.obj", m), Catch::Contains("non-finite vertex coordinates (vertex 2)"));
  CHECK_FALSE(std::filesystem::exists(d / "out.obj"));
}

TEST_CASE("check_mesh finds boundaries, non-manifold edges and vertices, components, orientation", "[core][mesh]") {
  const Mesh s = test::sphere_mesh(0.7, 0.1, 1.0);
  MeshReport r = check_mesh(s);
  CHECK(r.is_closed_outward_manifold());
  CHECK(r.components == 1);
  Mesh flipped = s;
  flipped.F.col(1).swap(flipped.F.col(2));
  CHECK(check_mesh(flipped).signed_volume < 0);
  CHECK_FALSE(check_mesh(flipped).is_closed_outward_manifold());
  // One face flipped: three misoriented edges.
  Mesh one = s;
  std::swap(one.F(0, 1), one.F(0, 2));
  CHECK(check_mesh(one).misoriented_edges == 3);
  // A hole.
  Mesh open = s;
  open.F = s.F.topRows(s.F.rows() - 1);
  CHECK(check_mesh(open).boundary_edges == 3);
  // Two spheres.
  const Mesh s2 = test::sphere_mesh(0.5, 0.1, 1.0, Eigen::Vector3d(3, 0, 0));
  Mesh two;
  two.V.resize(s.V.rows() + s2.V.rows(), 3);
  two.V << s.V, s2.V;
  two.F.resize(s.F.rows() + s2.F.rows(), 3);
  two.F << s.F, (s2.F.array() + static_cast<int>(s.V.rows())).matrix();
  CHECK(check_mesh(two).components == 2);
  // Three triangles on one edge; two triangles touching at one vertex (bowtie).
  Mesh fin;
  fin.V.resize(5, 3);
  fin.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
  fin.F.resize(3, 3);
  fin.F << 0, 1, 2, 1, 0, 3, 0, 1, 4;
  CHECK(check_mesh(fin).nonmanifold_edges == 1);
  Mesh bow;
  bow.V.resize(5, 3);
  bow.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, -1, 0, 0, -1, -1, 0;
  bow.F.resize(2, 3);
  bow.F << 0, 1, 2, 0, 3, 4;
  CHECK(check_mesh(bow).nonmanifold_vertices == 1);
  Mesh bad = s;
  bad.F(0, 0) = 1 << 28;
  CHECK_THROWS_AS(check_mesh(bad), InvalidInput);
}

TEST_CASE("shared meshes load with the topology their README states", "[core][mesh][real]") {
  const fs::path dir = test::shared_data() / "meshes";
  if (!fs::exists(dir)) {
    WARN("skipped: " << dir << " not found");
    return;
  }
  const MeshReport spot = check_mesh(read_mesh(dir / "spot.obj"));
  CHECK(spot.faces == 5856);
  CHECK(spot.closed());
  const MeshReport bunny = check_mesh(read_mesh(dir / "bunny.off"));
  CHECK(bunny.vertices == 3485);
  CHECK(bunny.is_closed_outward_manifold());
  const MeshReport sb = check_mesh(read_mesh(dir / "stanford-bunny.obj"));
  CHECK(sb.boundary_edges > 0);
  CHECK(sb.unreferenced_vertices > 0);
  const MeshReport ogre = check_mesh(read_mesh(dir / "ogre.obj"));
  CHECK(ogre.components == 44);
  CHECK_FALSE(ogre.manifold());
  const MeshReport suz = check_mesh(read_mesh(dir / "suzanne.obj"));
  CHECK(suz.components == 3);
  CHECK(suz.boundary_edges > 0);
}
