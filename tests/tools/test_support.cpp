// The tools' support layer: text specifications parsed into typed library options.
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/splat/edit/apply.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>

#include "fixtures.h"
#include "support/cli.h"
#include "support/render.h"

using namespace sd;
namespace fs = std::filesystem;

TEST_CASE("region specifications parse into the regions they name", "[tools][support]") {
  test::TempDir d;
  const Mesh m = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; }, Eigen::Vector3d::Constant(-1),
                               Eigen::Vector3d::Constant(1), 0.2);
  const Region s = parse_region("sphere:0.8,0,0,0.5");
  CHECK(s.kind == Region::Kind::Sphere);
  CHECK(s.center == Eigen::Vector3d(0.8, 0, 0));
  CHECK(s.radius == 0.5);
  const Region b = parse_region("box:0,-1,-1,1,1,1");
  CHECK(b.kind == Region::Kind::Box);
  CHECK(b.lo == Eigen::Vector3d(0, -1, -1));
  CHECK(b.hi == Eigen::Vector3d(1, 1, 1));
  const Region p = parse_region("plane:0,1,0,0.25");
  CHECK(p.kind == Region::Kind::Plane);
  CHECK(p.normal == Eigen::Vector3d(0, 1, 0));
  CHECK(p.offset == 0.25);
  CHECK(parse_region("all").kind == Region::Kind::All);
  CHECK(parse_region("indices:3,8,12").indices == std::vector<long long>{3, 8, 12});
  test::write_text(d / "idx.txt", "0, 1 2\n3\n");
  const Region f = parse_region("indices:" + (d / "idx.txt").string());
  CHECK(f.indices == std::vector<long long>{0, 1, 2, 3});
  CHECK(f.name == (d / "idx.txt").string());
  test::write_text(d / "list.json", "[4, 5]");
  CHECK(parse_region("indices:" + (d / "list.json").string()).indices == std::vector<long long>{4, 5});
  test::write_text(d / "v.json", R"({"vertices": [6]})");
  CHECK(parse_region("indices:" + (d / "v.json").string()).indices == std::vector<long long>{6});
  test::write_text(d / "r.json", R"({"sphere": [0.8, 0, 0, 0.5]})");
  CHECK(select_region(m, parse_region("indices:" + (d / "r.json").string())) == select_region(m, s));
  // Errors name the specification or file and the problem.
  CHECK_THROWS_WITH(parse_region("sphere:1,2"), Catch::Contains("region 'sphere:1,2': a sphere needs cx,cy,cz,r"));
  CHECK_THROWS_WITH(parse_region("cone:1,2,3"), Catch::Contains("unknown kind 'cone'"));
  CHECK_THROWS_WITH(parse_region("box:1,x,3,4,5,6"), Catch::Contains("region 'box:1,x,3,4,5,6': 'x' is not a number"));
  CHECK_THROWS_WITH(parse_region("sphere:0,0,0,nan"), Catch::Contains("'nan' is not a number"));
  CHECK_THROWS_WITH(parse_region("sphere"), Catch::Contains("expected KIND:VALUES or all"));
  CHECK_THROWS_WITH(parse_region("plane:0,0,0,1"), Catch::Contains("plane normal is zero"));
  test::write_text(d / "bad.txt", "1 2 x9\n");
  CHECK_THROWS_WITH(parse_region("indices:" + (d / "bad.txt").string()), Catch::Contains("'x9' is not a vertex index"));
  test::write_text(d / "bad.json", R"({"cone": 1})");
  CHECK_THROWS_WITH(parse_region("indices:" + (d / "bad.json").string()),
                    Catch::Contains("needs a list, or a 'vertices'"));
  // Indices must be integers: a float (or one beyond any integer type) is refused, not cast.
  for (const char* text : {R"({"vertices": [1, 2.5]})", R"([3, 1e300])", R"([-1e19])"}) {
    INFO(text);
    test::write_text(d / "float.json", text);
    CHECK_THROWS_WITH(parse_region("indices:" + (d / "float.json").string()), Catch::Contains("is not a vertex index"));
  }
  test::write_text(d / "range.txt", "1 99999\n");
  CHECK_THROWS_WITH(select_region(m, parse_region("indices:" + (d / "range.txt").string())),
                    Catch::Contains("range.txt: vertex index 99999 out of range"));
}

TEST_CASE("edit operations parse by name", "[tools][support]") {
  CHECK(parse_edit_op("translate") == EditOp::Translate);
  CHECK(parse_edit_op("rotate") == EditOp::Rotate);
  CHECK(parse_edit_op("scale") == EditOp::Scale);
  CHECK(parse_edit_op("bend") == EditOp::Bend);
  CHECK(parse_edit_op("twist") == EditOp::Twist);
  CHECK_THROWS_WITH(parse_edit_op("shear", "edits[0].op"), Catch::Contains("edits[0].op 'shear': expected translate"));
}

namespace {
// Writes an edit file with the given edits list (JSON text) next to a sphere cage.
std::string edit_error(const test::TempDir& d, const std::string& text) {
  write_file_atomic(d / "e.json", text);
  try {
    read_edit_file(d / "e.json");
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("edit files: cages from files, boxes and offsets, scripted targets, paths relative to the file",
          "[tools][support][edit]") {
  test::TempDir d;
  fs::create_directories(d / "sub");
  Mesh sphere = test::sphere_cage(0.3);
  sphere.V *= 0.5;
  write_obj(d / "sub" / "inner.obj", sphere);
  Mesh moved = sphere;
  moved.V.rowwise() += Eigen::RowVector3d(0.1, 0, 0);
  write_obj(d / "sub" / "moved.obj", moved);
  write_file_atomic(d / "sub" / "e.json", R"({
    "splatdeform_edit": 1, "scene": "../scene.ply",
    "edits": [
      {"name": "lift", "inner": "inner.obj", "outer": {"offset": 0.15},
       "target": {"ops": [{"op": "rotate", "axis": [0,0,1], "angle": 20, "center": [0,0,0]},
                          {"op": "translate", "by": [0.03, 0, 0], "region": "plane:1,0,0,0"}]},
       "mode": "continuous", "coords": "mvc"},
      {"inner": "inner.obj", "outer": {"box": [[-1,-1,-1],[1,1,1]]}, "target": "moved.obj", "mode": "discrete", "coords": "green"}
    ],
    "render": {"cameras": {"orbit": 4, "width": 64, "height": 48, "up": "z"}, "background": [0, 0, 0]},
    "frames": 12 })");
  const EditFile s = read_edit_file(d / "sub" / "e.json");
  CHECK(s.scene == d / "sub" / ".." / "scene.ply");
  REQUIRE(s.edits.size() == 2);
  const EditEntry& a = s.edits[0];
  CHECK(a.name == "lift");
  CHECK(a.where == "edits[0]");
  CHECK(a.outer_rule == "offset");
  CHECK(a.options.mode == NestedMode::Continuous);
  REQUIRE(a.ops.size() == 2);
  // Every vertex turned 20° about z, then those with x ≥ 0 (after the turn) moved by 0.03 in x.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (Eigen::Index i = 0; i < sphere.V.rows(); ++i) {
    Eigen::Vector3d want = R * sphere.V.row(i).transpose();
    if (want.x() >= 0) want.x() += 0.03;
    REQUIRE((a.target.row(i).transpose() - want).norm() < 1e-12);
  }
  // The offset cage is the sphere grown by 0.15 × its diagonal (radius 0.5 + 0.15·√3).
  const double grown = 0.5 + 0.15 * (sphere.V.colwise().maxCoeff() - sphere.V.colwise().minCoeff()).norm();
  for (Eigen::Index i = 0; i < a.outer.V.rows(); ++i) CHECK(a.outer.V.row(i).norm() == Approx(grown).epsilon(0.08));
  const EditEntry& b = s.edits[1];
  CHECK(b.name == "edits[1]");
  CHECK(b.options.mode == NestedMode::Discrete);
  CHECK(b.options.coords == Coords::Green);
  CHECK(b.target == moved.V);
  CHECK(b.outer.V.rows() == 8);
  CHECK(s.render.orbit == 4);
  CHECK(s.render.width == 64);
  CHECK(s.render.up == "z");
  CHECK(s.render.background[0] == 0.0f);
  CHECK(s.frames == 12);
  // Animation: halfway, the rotation has turned 10° about its centre (not a blend of the end
  // points, which would shrink the sphere) and the move is half done; the file target is halfway.
  const Eigen::Matrix3d half = Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::MatrixX3d mid = target_at(a, 0.5);
  for (Eigen::Index i = 0; i < sphere.V.rows(); ++i) {
    Eigen::Vector3d want = half * sphere.V.row(i).transpose();
    if (want.x() >= 0) want.x() += 0.015;
    REQUIRE((mid.row(i).transpose() - want).norm() < 1e-12);
  }
  CHECK(target_at(a, 0) == sphere.V);
  CHECK(target_at(a, 1) == a.target);
  CHECK((target_at(b, 0.25) - (sphere.V.array() + 0.0).matrix() - 0.25 * (moved.V - sphere.V)).norm() < 1e-12);
  CHECK(edit_maps(s, 0.5).size() == 2);
  CHECK(frame_time(0, 12) == 0.0);
  CHECK(frame_time(11, 12) == 1.0);
  CHECK(tools::parse_frame_range("", 12) == std::pair<int, int>(0, 12));
  CHECK(tools::parse_frame_range("3:7", 12) == std::pair<int, int>(3, 7));
  for (const char* bad : {"7:3", "3", "a:4", "0:13", "-1:2", "2:2"})
    CHECK_THROWS_AS(tools::parse_frame_range(bad, 12), InvalidInput);
}

TEST_CASE("edit files: every error is one line naming the file, the JSON path and the problem",
          "[tools][support][edit][errors]") {
  test::TempDir d;
  Mesh sphere = test::sphere_cage(0.3);
  sphere.V *= 0.5;
  write_obj(d / "inner.obj", sphere);
  write_obj(d / "few.obj", test::sphere_cage(0.45));  // another vertex count
  const std::string f = (d / "e.json").string();
  auto file = [](const std::string& edit, const std::string& extra = "") {
    return R"({"splatdeform_edit": 1, "scene": "s.ply", "edits": [)" + edit + "]" + extra + "}";
  };
  const std::string ok_edit =
      R"({"inner": "inner.obj", "outer": {"offset": 0.2}, "target": {"ops": [{"op": "translate", "by": [0.05,0,0]}]}})";
  CHECK(edit_error(d, file(ok_edit)) == "no error");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"scene": "s.ply", "edits": []})", f + ": splatdeform_edit: missing"},
      {R"({"splatdeform_edit": 2, "scene": "s.ply", "edits": []})",
       f + ": splatdeform_edit: version 2 is not supported"},
      {R"({"splatdeform_edit": 1, "scene": "s.ply", "edits": [], "extra": 1})", f + ": unknown key 'extra'"},
      {R"({"splatdeform_edit": 1, "scene": "s.ply", "edits": []})", f + ": edits: must be a non-empty list"},
      {"{not json", f + ": not valid JSON"},
      {file(R"({"inner": "inner.obj", "outr": {}, "target": "x.obj"})"), f + ": edits[0]: unknown key 'outr'"},
      {file(R"({"inner": "inner.obj", "target": "x.obj"})"), f + ": edits[0]: missing 'outer'"},
      {file(R"({"inner": "nothere.obj", "outer": {"offset": 0.2}, "target": "x.obj"})"), f + ": edits[0].inner: "},
      {file(
           R"({"inner": "inner.obj", "outer": {"box": [[-0.3,-0.3,-0.3],[0.3,0.3,0.3]]}, "target": {"ops": [{"op": "translate", "by": [0.1,0,0]}]}})"),
       f + ": edits[0].outer: outer cage does not strictly contain the inner cage ("},
      {file(
           R"({"inner": "inner.obj", "outer": {"offset": 0.05}, "target": {"ops": [{"op": "translate", "by": [0.9,0,0]}]}})"),
       f + ": edits[0].target: outer cage does not strictly contain the edited inner cage ("},
      {file(R"({"inner": "inner.obj", "outer": {"offset": 0.2}, "target": "few.obj"})"), f + ": edits[0].target: "},
      {file(R"({"inner": "inner.obj", "outer": {"offset": 0.2}, "target": {"ops": [{"op": "spin"}]}})"),
       f + ": edits[0].target.ops[0].op 'spin'"},
      {file(R"({"inner": "inner.obj", "outer": {"offset": 0.2}, "target": {"ops": [{"op": "rotate", "angel": 3}]}})"),
       f + ": edits[0].target.ops[0]: unknown key 'angel'"},
      {file(
           R"({"inner": "inner.obj", "outer": {"offset": 0.2}, "target": {"ops": [{"op": "rotate", "axis": [0,0]}]}})"),
       f + ": edits[0].target.ops[0].axis: must be a list of three numbers"},
      {file(R"({"inner": "inner.obj", "outer": {"offset": -1}, "target": "x.obj"})"),
       f + ": edits[0].outer.offset: must be positive"},
      {file(R"({"inner": {"box": [[0,0,0],[1,0,1]]}, "outer": {"offset": 0.2}, "target": "x.obj"})"),
       f + ": edits[0].inner.box: a box needs x0 < x1"},
      {file(R"({"inner": {"auto": {"region": "box:0,0,0,1,1,1"}}, "outer": {"offset": 0.2}, "target": "x.obj"})"),
       f + ": edits[0].inner.auto: give {\"region\": \"box:x0,y0,z0,x1,y1,z1\", \"vertices\": N}"},
      {file(
           R"({"inner": {"auto": {"region": "box:0,0,0,1,1,1", "vertices": 30}}, "outer": {"offset": 0.2}, "target": "x.obj"})"),
       f + ": edits[0].inner.auto: a cage built around a part of the scene needs the scene"},
      {file(
           R"({"inner": {"auto": {"region": "cube:1", "vertices": 30}}, "outer": {"offset": 0.2}, "target": "x.obj"})"),
       f + ": edits[0].inner.auto.region: "},
      {file(
           R"({"inner": {"auto": {"region": "box:0,0,0,1,1,1", "vertices": 3}}, "outer": {"offset": 0.2}, "target": "x.obj"})"),
       f + ": edits[0].inner.auto.vertices: must be in 8..100000"},
      {file(ok_edit.substr(0, ok_edit.size() - 1) + R"(, "mode": "smooth"})"),
       f + ": edits[0].mode: must be \"continuous\" or \"discrete\""},
      {file(ok_edit.substr(0, ok_edit.size() - 1) + R"(, "coords": 3})"), f + ": edits[0].coords: must be a string"},
      {file(ok_edit, R"(, "frames": -1)"), f + ": frames: must be in 0..100000, not -1"},
      {file(ok_edit, R"(, "render": {"cameras": {"orbit": 4, "up": "w"}})"),
       f + ": render.cameras.up: must be x, y, z"},
      {file(ok_edit, R"(, "render": {"cameras": "missing.json"})"), f + ": render.cameras: "},
  };
  for (const auto& [text, want] : cases) {
    INFO(text);
    const std::string got = edit_error(d, text);
    CHECK_THAT(got, Catch::StartsWith(want));
    CHECK(got.find('\n') == std::string::npos);
  }
}

namespace {
// A blob of small Gaussians filling the middle of a region's box: content for auto inner cages.
Gaussians blob_in(const Region& r) {
  const Eigen::Vector3d lo =
      r.kind == Region::Kind::Box ? Eigen::Vector3d(r.lo.cwiseMin(r.hi)) : Eigen::Vector3d::Constant(-1);
  const Eigen::Vector3d hi =
      r.kind == Region::Kind::Box ? Eigen::Vector3d(r.lo.cwiseMax(r.hi)) : Eigen::Vector3d::Constant(1);
  const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.3 * (hi - lo);
  Gaussians g;
  g.resize(6 * 6 * 6, 0);
  Eigen::Index n = 0;
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 6; ++i, ++n) {
        const Eigen::Vector3d p = c + ((Eigen::Vector3d(i, j, k) / 5.0).array() * 2 - 1).matrix().cwiseProduct(h);
        g.means.row(n) = p.cast<float>().transpose();
        g.rotations.row(n) << 1, 0, 0, 0;
        g.log_scales.row(n) = (h / 10).array().log().cast<float>().transpose();
        g.opacity_logits(n) = 4;
      }
  return g;
}
}  // namespace

TEST_CASE("edit files: an auto inner cage is built around the scene's content in its region",
          "[tools][support][edit]") {
  test::TempDir d;
  write_file_atomic(d / "e.json", R"({
    "splatdeform_edit": 1, "scene": "scene.ply",
    "edits": [{"inner": {"auto": {"region": "box:-1,-1,-1,1,2,1", "vertices": 40}}, "outer": {"offset": 0.3},
               "target": {"ops": [{"op": "translate", "by": [0.05, 0, 0]}]}, "mode": "discrete"}] })");
  fs::path asked;
  Region got;
  const EditFile s = read_edit_file(d / "e.json", [&](const fs::path& scene, const Region& r) {
    asked = scene, got = r;
    return blob_in(r);
  });
  CHECK(asked == d / "scene.ply");
  CHECK(got.kind == Region::Kind::Box);
  REQUIRE(s.edits.size() == 1);
  const EditEntry& e = s.edits[0];
  CHECK(e.inner_rule == "auto");
  CHECK(e.inner.V.rows() >= 8);
  CHECK(e.inner.V.rows() <= 40);
  // The cage holds the content it was built around, and stays near it.
  const Gaussians blob = blob_in(got);
  const MvcEvaluator inside(e.inner);
  MvcEvaluator::Scratch scratch;
  std::vector<double> w(static_cast<std::size_t>(e.inner.V.rows()));
  for (Eigen::Index i = 0; i < blob.size(); ++i)
    CHECK(inside.evaluate(blob.means.row(i).cast<double>().transpose(), w.data(), nullptr, scratch, true) >= 0.5);
  const Eigen::Vector3d ext = e.inner.V.colwise().maxCoeff() - e.inner.V.colwise().minCoeff();
  CHECK(ext.x() <
        1.8);  // the blob spans 1.2 in x (1.56 with its Gaussians three deviations out); not the region box (2)
  // A region that selects nothing of the scene.
  CHECK_THROWS_WITH(read_edit_file(d / "e.json", [](const fs::path&, const Region&) { return Gaussians(); }),
                    Catch::Contains("edits[0].inner.auto.region: selects 0 of the scene's Gaussians or cells"));
  // gaussians_in keeps the centres inside the region.
  Gaussians two;
  two.resize(2, 0);
  two.means << 0, 0, 0, 5, 5, 5;
  CHECK(gaussians_in(two, got).size() == 1);
}

TEST_CASE("edit files: the examples in scenes/edits are valid", "[tools][support][edit]") {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(SD_SOURCE_DIR) / "scenes" / "edits")) {
    if (entry.path().extension() != ".json") continue;
    INFO(entry.path());
    const EditFile s = read_edit_file(entry.path(), [](const fs::path&, const Region& r) { return blob_in(r); });
    CHECK(!s.edits.empty());
    CHECK(s.scene.extension() == ".ngp");
    ++n;
  }
  CHECK(n >= 3);
}

TEST_CASE("draw_wireframe: a cage's edges where the camera sees them, nothing behind it", "[tools][image]") {
  const Camera cam = test::front_camera(64, 48, 60);
  const Mesh box = box_mesh(Eigen::Vector3d(-0.5, -0.4, 3), Eigen::Vector3d(0.5, 0.4, 4));
  Image img(64, 48, 3, 0.0f);
  const std::size_t n = tools::draw_wireframe(img, box, cam, {1.0f, 0.0f, 1.0f});
  CHECK(n > 100);
  auto magenta = [&](long x, long y) {
    return img.at(int(x), int(y), 0) == 1.0f && img.at(int(x), int(y), 1) == 0.0f && img.at(int(x), int(y), 2) == 1.0f;
  };
  // Every corner where the rasterizer would put it (Camera::project: pixel centres at integers).
  for (Eigen::Index v = 0; v < box.V.rows(); ++v) {
    const Eigen::Vector2d uv = cam.project(box.V.row(v).transpose());
    INFO("vertex " << v << " at " << uv.transpose());
    CHECK(magenta(std::lround(uv.x()), std::lround(uv.y())));
  }
  // The image's corners are far from the box's outline: untouched.
  CHECK(!magenta(0, 0));
  CHECK(!magenta(63, 47));
  std::size_t lit = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) lit += magenta(x, y);
  CHECK(lit <= n);
  // Behind the camera: nothing. Through the near plane: only the part in front.
  Image behind(64, 48, 3, 0.0f);
  CHECK(tools::draw_wireframe(behind, box_mesh(Eigen::Vector3d(-0.5, -0.4, -4), Eigen::Vector3d(0.5, 0.4, -3)), cam,
                              {1, 1, 1}) == 0);
  Image through(64, 48, 3, 0.0f);
  const std::size_t m = tools::draw_wireframe(
      through, box_mesh(Eigen::Vector3d(-0.5, -0.4, -2), Eigen::Vector3d(0.5, 0.4, 3)), cam, {1, 1, 1});
  CHECK(m > 20);
  CHECK(m < 10 * (64 + 48));  // clipped to the image, not drawn out to the projected infinity
}
