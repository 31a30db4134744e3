#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/splat/camera.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

TEST_CASE("cameras.json round trip", "[splat][camera]") {
  test::TempDir d;
  std::vector<Camera> cams;
  Rng rng(3);
  for (int k = 0; k < 5; ++k) {
    Camera c;
    c.id = k;
    c.name = "img_" + std::to_string(k);
    c.width = 640 + k;
    c.height = 480;
    c.fx = 500 + k;
    c.fy = 510;
    c.cx = k == 2 ? 300.25 : c.width / 2.0;
    c.cy = c.height / 2.0;
    const Eigen::Matrix3d R =
        Eigen::Quaterniond(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized().toRotationMatrix();
    c.set_pose(Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()), R);
    cams.push_back(c);
  }
  write_cameras_json(d / "cameras.json", cams);
  const auto back = read_cameras_json(d / "cameras.json");
  REQUIRE(back.size() == cams.size());
  for (std::size_t k = 0; k < cams.size(); ++k) {
    CHECK(back[k].name == cams[k].name);
    CHECK(back[k].id == cams[k].id);
    CHECK(back[k].width == cams[k].width);
    CHECK(back[k].fx == cams[k].fx);
    CHECK(back[k].cx == cams[k].cx);
    CHECK((back[k].R - cams[k].R).norm() < 1e-12);
    CHECK((back[k].t - cams[k].t).norm() < 1e-12);
  }
}

TEST_CASE("INRIA cameras.json conventions: rotation is camera-to-world, position the centre", "[splat][camera]") {
  test::TempDir d;
  // Camera at (0,0,-5) looking down +z (identity rotation): the origin projects to the centre.
  test::write_text(d / "c.json", R"([{"id":0,"img_name":"a","width":100,"height":80,"position":[0,0,-5],)"
                                 R"("rotation":[[1,0,0],[0,1,0],[0,0,1]],"fx":50,"fy":50}])");
  const auto cams = read_cameras_json(d / "c.json");
  REQUIRE(cams.size() == 1);
  double z;
  const Eigen::Vector2d uv = cams[0].project(Eigen::Vector3d::Zero(), &z);
  CHECK(z == Approx(5));
  CHECK(uv.x() == Approx(49.5));  // (W−1)/2: pixel centres at integers, as the INRIA rasterizer
  CHECK(uv.y() == Approx(39.5));
  // +x world is to the right, +y world is down in the image (OpenCV axes).
  CHECK(cams[0].project(Eigen::Vector3d(1, 0, 0)).x() > 49.5);
  CHECK(cams[0].project(Eigen::Vector3d(0, 1, 0)).y() > 39.5);
}

TEST_CASE("NeRF transforms.json: OpenGL camera-to-world, focal from camera_angle_x", "[splat][camera]") {
  test::TempDir d;
  // Camera at (0,0,4) with identity transform looks down −z towards the origin (OpenGL).
  test::write_text(d / "transforms_test.json",
                   R"({"camera_angle_x": 0.6911112070083618, "w": 200, "h": 100, "frames": [)"
                   R"({"file_path": "./test/r_0", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}]})");
  const NerfTransforms t = read_nerf_transforms(d / "transforms_test.json");
  CHECK(!t.box);
  const auto& frames = t.frames;
  REQUIRE(frames.size() == 1);
  // A scene box must be two corners with lo < hi.
  const std::string frame =
      R"("frames": [{"file_path": "a", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]}])";
  test::write_text(d / "transforms_box.json",
                   R"({"camera_angle_x": 0.7, "w": 8, "h": 8, "sd_box": [[0,0,0],[1,1]], )" + frame + "}");
  CHECK_THROWS_WITH(read_nerf_transforms(d / "transforms_box.json"),
                    Catch::Contains("transforms_box.json: 'sd_box' must be [[x,y,z],[x,y,z]]"));
  test::write_text(d / "transforms_box.json",
                   R"({"camera_angle_x": 0.7, "w": 8, "h": 8, "sd_box": [[0,3,0],[1,1,1]], )" + frame + "}");
  CHECK_THROWS_WITH(read_nerf_transforms(d / "transforms_box.json"), Catch::Contains("'sd_box' is empty"));
  test::write_text(d / "transforms_box.json",
                   R"({"camera_angle_x": 0.7, "w": 8, "h": 8, "sd_box": [[0,-1,0],[1,1,2.5]], )" + frame + "}");
  CHECK(*read_nerf_transforms(d / "transforms_box.json").box == std::array<float, 6>{0, -1, 0, 1, 1, 2.5f});
  const Camera& c = frames[0].camera;
  CHECK(c.fx == Approx(0.5 * 200 / std::tan(0.5 * 0.6911112070083618)));
  CHECK(c.name == "r_0");
  double z;
  const Eigen::Vector2d uv = c.project(Eigen::Vector3d::Zero(), &z);
  CHECK(z == Approx(4));
  CHECK(uv.x() == Approx(99.5));
  CHECK(uv.y() == Approx(49.5));
  // A point above the origin (+y world, up in OpenGL) appears above the centre (smaller v).
  CHECK(c.project(Eigen::Vector3d(0, 0.5, 0)).y() < 49.5);
  CHECK(c.project(Eigen::Vector3d(0.5, 0, 0)).x() > 99.5);
}

TEST_CASE("write_nerf_transforms round-trips poses, intrinsics and the scene box", "[splat][camera]") {
  test::TempDir d;
  OrbitOptions oo;
  oo.count = 5, oo.width = 40, oo.height = 30;
  Eigen::Matrix<float, 2, 3, Eigen::RowMajor> pts;
  pts << -1, -1, -1, 1, 1, 1;
  const std::vector<Camera> cams = orbit_cameras(pts, oo);
  std::vector<std::string> paths;
  for (std::size_t k = 0; k < cams.size(); ++k) paths.push_back("./test/r_" + std::to_string(k));
  const std::array<float, 6> box{-1, -2, -3, 1, 2, 3};
  write_nerf_transforms(d / "transforms_test.json", cams, paths, &box);
  const NerfTransforms read = read_nerf_transforms(d / "transforms_test.json");
  REQUIRE(read.box);
  CHECK(*read.box == box);
  const auto& back = read.frames;
  REQUIRE(back.size() == cams.size());
  for (std::size_t k = 0; k < cams.size(); ++k) {
    const Camera& a = cams[k];
    const Camera& b = back[k].camera;
    CHECK((a.R - b.R).cwiseAbs().maxCoeff() < 1e-9);
    CHECK((a.t - b.t).cwiseAbs().maxCoeff() < 1e-9);
    CHECK(b.fx == Approx(a.fx));
    CHECK(b.cx == Approx(a.cx));
    CHECK(b.width == 40);
    CHECK(b.name == "r_" + std::to_string(k));
  }
  CHECK(test::read_bytes(d / "transforms_test.json").find("sd_box") != std::string::npos);
  std::vector<Camera> mixed = cams;
  mixed[1].fx *= 2;
  CHECK_THROWS_WITH(write_nerf_transforms(d / "x.json", mixed, paths), Catch::Contains("share their intrinsics"));
}

TEST_CASE("camera files with errors are rejected with the entry named", "[splat][camera][errors]") {
  test::TempDir d;
  test::write_text(d / "a.json", "{not json");
  CHECK_THROWS_AS(read_cameras_json(d / "a.json"), InvalidInput);
  test::write_text(d / "b.json",
                   R"([{"width":10,"height":10,"fx":5,"fy":5,"position":[0,0],"rotation":[[1,0,0],[0,1,0],[0,0,1]]}])");
  CHECK_THROWS_WITH(read_cameras_json(d / "b.json"), Catch::Contains("camera 0") && Catch::Contains("position"));
  test::write_text(
      d / "c.json",
      R"([{"width":10,"height":10,"fx":-5,"fy":5,"position":[0,0,0],"rotation":[[1,0,0],[0,1,0],[0,0,1]]}])");
  CHECK_THROWS_WITH(read_cameras_json(d / "c.json"), Catch::Contains("focal"));
  test::write_text(
      d / "d.json",
      R"([{"width":10,"height":10,"fx":5,"fy":5,"position":[0,0,0],"rotation":[[2,0,0],[0,1,0],[0,0,1]]}])");
  CHECK_THROWS_WITH(read_cameras_json(d / "d.json"), Catch::Contains("orthonormal"));
  // Image sizes are whole pixel counts: 16.5 is not rounded to 16, 1e300 not wrapped to anything.
  test::write_text(
      d / "e.json",
      R"([{"width":16.5,"height":10,"fx":5,"fy":5,"position":[0,0,0],"rotation":[[1,0,0],[0,1,0],[0,0,1]]}])");
  CHECK_THROWS_WITH(read_cameras_json(d / "e.json"),
                    Catch::Contains("e.json: camera 0: 'width' 16.5 is not a whole number of pixels"));
  test::write_text(
      d / "f.json",
      R"([{"width":16,"height":1e300,"fx":5,"fy":5,"position":[0,0,0],"rotation":[[1,0,0],[0,1,0],[0,0,1]]}])");
  CHECK_THROWS_WITH(read_cameras_json(d / "f.json"), Catch::Contains("'height'"));
  test::write_text(d / "g.json", R"({"camera_angle_x": 0.7, "w": 8.25, "h": 8, "frames": []})");
  CHECK_THROWS_WITH(read_nerf_transforms(d / "g.json"), Catch::Contains("'w' 8.25 is not a whole number of pixels"));
}

TEST_CASE("orbit cameras keep the robust bounds in frame and beyond the near plane", "[splat][camera]") {
  Rng rng(5);
  for (double size : {0.05, 1.0, 40.0}) {
    Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> pts(2000, 3);
    for (int i = 0; i < 2000; ++i)
      pts.row(i) << float(size * rng.normal() + 3), float(size * 0.5 * rng.normal()), float(size * rng.normal() - 1);
    pts.row(0) << 1e4f, 1e4f, 1e4f;  // a floater must not pull the cameras away
    OrbitOptions o;
    o.count = 8;
    o.width = 320;
    o.height = 240;
    const auto cams = orbit_cameras(pts, o);
    REQUIRE(cams.size() == 8);
    CHECK(cams[3].name == "orbit_003");
    for (const auto& c : cams) {
      int inside = 0;
      for (int i = 1; i < 2000; ++i) {
        double z;
        const Eigen::Vector2d uv = c.project(pts.row(i).cast<double>().transpose(), &z);
        inside += z > 0.2 && uv.x() >= 0 && uv.x() < 320 && uv.y() >= 0 && uv.y() < 240;
      }
      CHECK(inside > 1900);  // nearly all points (not the floater) are seen
      CHECK((c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-9);
    }
  }
}
