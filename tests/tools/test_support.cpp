// The tools' support layer: text specifications parsed into typed library options.
#include <catch2/catch.hpp>

#include <sd/core/error.h>
#include <sd/core/mesh/implicit.h>

#include "fixtures.h"
#include "spec.h"

#include <algorithm>

using namespace sd;

TEST_CASE("region specifications parse into the regions they name", "[tools][support]") {
  test::TempDir d;
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                               Eigen::Vector3d::Constant(1), 0.2);
  const Region s = tools::parse_region("sphere:0.8,0,0,0.5");
  CHECK(s.kind == Region::Kind::Sphere);
  CHECK(s.center == Eigen::Vector3d(0.8, 0, 0));
  CHECK(s.radius == 0.5);
  const Region b = tools::parse_region("box:0,-1,-1,1,1,1");
  CHECK(b.kind == Region::Kind::Box);
  CHECK(b.lo == Eigen::Vector3d(0, -1, -1));
  CHECK(b.hi == Eigen::Vector3d(1, 1, 1));
  const Region p = tools::parse_region("plane:0,1,0,0.25");
  CHECK(p.kind == Region::Kind::Plane);
  CHECK(p.normal == Eigen::Vector3d(0, 1, 0));
  CHECK(p.offset == 0.25);
  CHECK(tools::parse_region("all").kind == Region::Kind::All);
  CHECK(tools::parse_region("indices:3,8,12").indices == std::vector<long long>{3, 8, 12});
  test::write_text(d / "idx.txt", "0, 1 2\n3\n");
  const Region f = tools::parse_region("indices:" + (d / "idx.txt").string());
  CHECK(f.indices == std::vector<long long>{0, 1, 2, 3});
  CHECK(f.name == (d / "idx.txt").string());
  test::write_text(d / "list.json", "[4, 5]");
  CHECK(tools::parse_region("indices:" + (d / "list.json").string()).indices == std::vector<long long>{4, 5});
  test::write_text(d / "v.json", R"({"vertices": [6]})");
  CHECK(tools::parse_region("indices:" + (d / "v.json").string()).indices == std::vector<long long>{6});
  test::write_text(d / "r.json", R"({"sphere": [0.8, 0, 0, 0.5]})");
  CHECK(select_region(m, tools::parse_region("indices:" + (d / "r.json").string())) == select_region(m, s));
  // Errors name the specification or file and the problem.
  CHECK_THROWS_WITH(tools::parse_region("sphere:1,2"), Catch::Contains("region 'sphere:1,2': a sphere needs cx,cy,cz,r"));
  CHECK_THROWS_WITH(tools::parse_region("cone:1,2,3"), Catch::Contains("unknown kind 'cone'"));
  CHECK_THROWS_WITH(tools::parse_region("box:1,x,3,4,5,6"), Catch::Contains("region 'box:1,x,3,4,5,6': 'x' is not a number"));
  CHECK_THROWS_WITH(tools::parse_region("sphere:0,0,0,nan"), Catch::Contains("'nan' is not a number"));
  CHECK_THROWS_WITH(tools::parse_region("sphere"), Catch::Contains("expected KIND:VALUES or all"));
  CHECK_THROWS_WITH(tools::parse_region("plane:0,0,0,1"), Catch::Contains("plane normal is zero"));
  test::write_text(d / "bad.txt", "1 2 x9\n");
  CHECK_THROWS_WITH(tools::parse_region("indices:" + (d / "bad.txt").string()), Catch::Contains("'x9' is not a vertex index"));
  test::write_text(d / "bad.json", R"({"cone": 1})");
  CHECK_THROWS_WITH(tools::parse_region("indices:" + (d / "bad.json").string()), Catch::Contains("needs a list, or a 'vertices'"));
  // Indices must be integers: a float (or one beyond any integer type) is refused, not cast.
  for (const char* text : {R"({"vertices": [1, 2.5]})", R"([3, 1e300])", R"([-1e19])"}) {
    INFO(text);
    test::write_text(d / "float.json", text);
    CHECK_THROWS_WITH(tools::parse_region("indices:" + (d / "float.json").string()), Catch::Contains("is not a vertex index"));
  }
  test::write_text(d / "range.txt", "1 99999\n");
  CHECK_THROWS_WITH(select_region(m, tools::parse_region("indices:" + (d / "range.txt").string())),
                    Catch::Contains("range.txt: vertex index 99999 out of range"));
}

TEST_CASE("edit operations parse by name", "[tools][support]") {
  CHECK(tools::parse_edit_op("translate") == EditOp::Translate);
  CHECK(tools::parse_edit_op("rotate") == EditOp::Rotate);
  CHECK(tools::parse_edit_op("scale") == EditOp::Scale);
  CHECK(tools::parse_edit_op("bend") == EditOp::Bend);
  CHECK(tools::parse_edit_op("twist") == EditOp::Twist);
  CHECK_THROWS_WITH(tools::parse_edit_op("shear", "edits[0].op"), Catch::Contains("edits[0].op 'shear': expected translate"));
}
