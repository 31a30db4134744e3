// Scene boxes from the data (sd_box, instant-ngp's keys, the cameras), the dataset variants users
// bring (per-frame intrinsics, file paths without extensions, JPEGs, holdout splits) and their errors.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/radiance/bounds.h>
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <sstream>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
// A NeRF frame (OpenGL camera-to-world) for a camera at `eye` looking at `target`.
std::string frame_json(const std::string& file, const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                       const std::string& extra = "") {
  Eigen::Matrix3d c2w = look_at(eye, target, Eigen::Vector3d::UnitY());  // OpenCV axes
  c2w.col(1) = -c2w.col(1), c2w.col(2) = -c2w.col(2);                    // → OpenGL
  std::ostringstream s;
  s.precision(17);
  s << R"({"file_path": ")" << file << R"(", )" << extra << R"("transform_matrix": [)";
  for (int r = 0; r < 3; ++r) s << "[" << c2w(r, 0) << "," << c2w(r, 1) << "," << c2w(r, 2) << "," << eye(r) << "],";
  s << "[0,0,0,1]]}";
  return s.str();
}
// Cameras on a sphere of radii 6–9 around `centre`, looking at it.
std::vector<Eigen::Vector3d> ring(const Eigen::Vector3d& centre, int n) {
  std::vector<Eigen::Vector3d> eyes;
  for (int i = 0; i < n; ++i) {
    const double z = 0.8 - 1.4 * (i + 0.5) / n, r = std::sqrt(1 - z * z), phi = 2.399963 * i;
    eyes.push_back(centre +
                   (6 + 3 * std::fmod(0.618 * i, 1.0)) * Eigen::Vector3d(r * std::cos(phi), z, r * std::sin(phi)));
  }
  return eyes;
}
std::string transforms_json(const std::vector<std::string>& frames,
                            const std::string& top = R"("camera_angle_x": 0.7, "w": 16, "h": 16)") {
  std::string s = "{" + top + R"(, "frames": [)";
  for (std::size_t k = 0; k < frames.size(); ++k) s += (k ? "," : "") + frames[k];
  return s + "]}";
}
}  // namespace

TEST_CASE("instant-ngp's scale, offset and aabb_scale give the world box of its unit cube", "[radiance][bounds]") {
  test::TempDir d;
  const double scale = 0.25;
  const Eigen::Vector3d offset(0.2, 0.4, 0.7);
  const Eigen::Vector3d eye(1, 2, 9), target(0.5, 0.3, -1);
  test::write_text(d / "transforms.json",
                   transforms_json({frame_json("a.png", eye, target)},
                                   R"("fl_x": 20, "fl_y": 22, "cx": 15, "cy": 13, "w": 32, "h": 24, "scale": 0.25, )"
                                   R"("offset": [0.2, 0.4, 0.7], "aabb_scale": 4)"));
  const NerfTransforms t = read_nerf_transforms(d / "transforms.json");
  REQUIRE(t.ngp.any());
  const SceneBox b = choose_scene_box(t, BoxSource::Auto, "t");
  CHECK(b.rule == "instant-ngp");
  CHECK(b.wants_outer);  // aabb_scale 4
  CHECK(b.aabb_scale == 4);
  // instant-ngp (nerf_matrix_to_ngp): x_ngp = cycle(p·scale + offset), rows x, y, z ← y, z, x; its
  // unit cube is [0, 1]³. Written out independently here.
  auto to_ngp = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = p * scale + offset;
    return Eigen::Vector3d(q.y(), q.z(), q.x());
  };
  const Eigen::Vector3d lo(b.lo[0], b.lo[1], b.lo[2]), hi(b.hi[0], b.hi[1], b.hi[2]);
  CHECK((to_ngp(lo) - Eigen::Vector3d::Zero()).norm() < 1e-6);
  CHECK((to_ngp(hi) - Eigen::Vector3d::Ones()).norm() < 1e-6);
  // The known camera sees a known point at the same pixel in both spaces: instant-ngp's camera is
  // the file's matrix with columns 1, 2 negated (OpenGL → OpenCV), translation scaled and offset,
  // rows cycled.
  Eigen::Matrix<double, 3, 4> m;
  {
    Eigen::Matrix3d c2w = look_at(eye, target, Eigen::Vector3d::UnitY());
    c2w.col(1) = -c2w.col(1), c2w.col(2) = -c2w.col(2);  // as written in the file
    m << c2w, eye;
  }
  Eigen::Matrix<double, 3, 4> ngp = m;
  ngp.col(1) *= -1, ngp.col(2) *= -1;
  ngp.col(3) = ngp.col(3) * scale + offset;
  const Eigen::Matrix<double, 3, 4> cycled =
      (Eigen::Matrix<double, 3, 4>() << ngp.row(1), ngp.row(2), ngp.row(0)).finished();
  const Eigen::Vector3d p(0.8, 0.1, 0.4);
  const Eigen::Vector3d pc = cycled.leftCols<3>().transpose() * (to_ngp(p) - cycled.col(3));
  // Pixel (u, v) of the point with pixel centres at integers (the Camera::project convention).
  const Eigen::Vector2d expect(20 * pc.x() / pc.z() + 15 - 0.5, 22 * pc.y() / pc.z() + 13 - 0.5);
  const Eigen::Vector2d got = t.frames[0].camera.project(p);
  CHECK((got - expect).norm() < 1e-9);
  CHECK(got.x() > 0);
  CHECK(got.x() < 32);  // and it is in the image, so the check is not vacuous
  // Without any key: instant-ngp's defaults are not applied (the cameras decide); "aabb" fits a
  // box isotropically with its centre at the cube's.
  InstantNgpKeys k;
  k.aabb = std::array<float, 6>{1, 2, 3, 3, 3, 3.5f};
  const SceneBox a = box_from_instant_ngp(k);
  CHECK(a.lo[0] == Approx(1));
  CHECK(a.hi[0] == Approx(3));
  CHECK(a.lo[1] == Approx(1.5));
  CHECK(a.hi[1] == Approx(3.5));
  CHECK(a.lo[2] == Approx(2.25));
  CHECK(a.hi[2] == Approx(4.25));
  CHECK(!a.wants_outer);
  // The NeRF-synthetic defaults: scale 0.33, offset 0.5 → [−1.5, 1.5]³ (instant-ngp's reading of
  // a file with only aabb_scale 1).
  InstantNgpKeys def;
  def.aabb_scale = 1;
  const SceneBox n = box_from_instant_ngp(def);
  CHECK(n.lo[0] == Approx(-0.5 / 0.33));
  CHECK(n.hi[2] == Approx(0.5 / 0.33));
}

TEST_CASE("sd_box comes first, then instant-ngp's keys, then the cameras", "[radiance][bounds]") {
  test::TempDir d;
  const Eigen::Vector3d c(3, 4, 5);
  std::vector<std::string> frames;
  for (const auto& e : ring(c, 12)) frames.push_back(frame_json("a.png", e, c));
  test::write_text(
      d / "all.json",
      transforms_json(frames, R"("camera_angle_x": 0.7, "w": 16, "h": 16, "sd_box": [[0,0,0],[1,1,1]], "scale": 2)"));
  test::write_text(d / "ngp.json", transforms_json(frames, R"("camera_angle_x": 0.7, "w": 16, "h": 16, "scale": 2)"));
  test::write_text(d / "none.json", transforms_json(frames));
  CHECK(choose_scene_box(read_nerf_transforms(d / "all.json"), BoxSource::Auto, "t").rule == "sd_box");
  CHECK(choose_scene_box(read_nerf_transforms(d / "ngp.json"), BoxSource::Auto, "t").rule == "instant-ngp");
  CHECK(choose_scene_box(read_nerf_transforms(d / "ngp.json"), BoxSource::Cameras, "t").rule == "cameras");
  CHECK(choose_scene_box(read_nerf_transforms(d / "none.json"), BoxSource::Auto, "t").rule == "cameras");
  CHECK_THROWS_WITH(choose_scene_box(read_nerf_transforms(d / "none.json"), BoxSource::File, "none.json"),
                    Catch::Contains("none.json: --box-from file, but the file has neither"));
  // Cameras inside a given box: the scene surrounds them, an outer region is wanted.
  test::write_text(
      d / "inside.json",
      transforms_json(frames, R"("camera_angle_x": 0.7, "w": 16, "h": 16, "sd_box": [[-20,-20,-20],[20,20,20]])"));
  const SceneBox in = choose_scene_box(read_nerf_transforms(d / "inside.json"), BoxSource::Auto, "t");
  CHECK(in.cameras_inside == 12);
  CHECK(in.wants_outer);
  CHECK(!choose_scene_box(read_nerf_transforms(d / "all.json"), BoxSource::Auto, "t").wants_outer);
  // A box given by hand around the cameras: they are inside, the outer region is wanted.
  std::vector<Camera> cams;
  for (const NerfFrame& f : read_nerf_transforms(d / "none.json").frames) cams.push_back(f.camera);
  const SceneBox g = given_box({1, 2, 3}, {4, 5, 6}, cams);
  CHECK(g.hi[2] == 6);
  CHECK(g.rule == "--box");
  CHECK(g.cameras == 12);
  CHECK(g.cameras_inside == 0);
  CHECK(!g.wants_outer);
  CHECK(given_box({-20, -20, -20}, {20, 20, 20}, cams).wants_outer);
  CHECK_THROWS_WITH(given_box({1, 2, 3}, {0, 5, 6}, cams), Catch::Contains("upper corner"));
}

TEST_CASE("the camera box centres on where the optical axes meet and contains what they frame", "[radiance][bounds]") {
  const Eigen::Vector3d c(-40, 7, 12);
  std::vector<Camera> cams;
  for (const auto& e : ring(c, 30)) {
    Camera cam;
    cam.width = 64, cam.height = 48, cam.fx = cam.fy = 60, cam.cx = 32, cam.cy = 24;
    // Aimed a little off the centre each (up to 0.2 units), as hand-held views are.
    const Eigen::Vector3d aim = c + 0.2 * Eigen::Vector3d(std::sin(e.x()), std::cos(e.y()), std::sin(e.z()));
    cam.set_pose(e, look_at(e, aim, Eigen::Vector3d::UnitY()));
    cams.push_back(cam);
  }
  const SceneBox b = box_from_cameras(cams, "t");
  CHECK(b.rule == "cameras");
  CHECK(b.cameras_seeing_focus == 30);
  const Eigen::Vector3d focus(b.focus[0], b.focus[1], b.focus[2]);
  CHECK((focus - c).norm() < 0.2);
  // Every camera frames a ball of radius depth·(24/60) at the centre; the nearest (6 units) frames
  // 2.4 units. The box holds that ball and is not vastly larger (farthest 9 → 3.6).
  for (int k = 0; k < 3; ++k) {
    CHECK(b.lo[static_cast<std::size_t>(k)] < c(k) - 2.4);
    CHECK(b.hi[static_cast<std::size_t>(k)] > c(k) + 2.4);
    CHECK(b.hi[static_cast<std::size_t>(k)] - b.lo[static_cast<std::size_t>(k)] < 2 * 0.5 * 9 * 64 / 60.0 + 0.5);
  }
}

TEST_CASE("cameras that do not look at a common region are refused with a clear error", "[radiance][bounds][errors]") {
  std::vector<Camera> out, parallel;
  for (int i = 0; i < 8; ++i) {
    Camera cam;
    cam.width = cam.height = 32, cam.fx = cam.fy = 30, cam.cx = cam.cy = 16;
    const double a = i * M_PI / 4;
    const Eigen::Vector3d e(3 * std::cos(a), 0, 3 * std::sin(a));
    cam.set_pose(e, look_at(e, 2 * e, Eigen::Vector3d::UnitY()));  // looking outward
    out.push_back(cam);
    cam.set_pose(Eigen::Vector3d(i, 0.1 * i, 0),
                 look_at(Eigen::Vector3d(i, 0.1 * i, 0), Eigen::Vector3d(i, 0.1 * i, 5), Eigen::Vector3d::UnitY()));
    parallel.push_back(cam);  // a forward-facing capture
  }
  CHECK_THROWS_WITH(box_from_cameras(out, "ring.json"),
                    Catch::Contains("ring.json: the cameras do not look at a common region") &&
                        Catch::Contains("in view of only 0 of 8 cameras") && Catch::Contains("--box"));
  CHECK_THROWS_WITH(box_from_cameras(parallel, "ff.json"),
                    Catch::Contains("ff.json: the cameras' optical axes are (nearly) parallel"));
  CHECK_THROWS_WITH(box_from_cameras({out[0]}, "one.json"), Catch::Contains("fewer than 2 cameras"));
}

TEST_CASE("datasets as users have them: per-frame intrinsics, paths without extension, JPEGs, holdout",
          "[radiance][bounds][dataset]") {
  test::TempDir d;
  fs::create_directories(d / "images");
  Image rgb(20, 10, 3), rgba(12, 12, 4);
  for (std::size_t k = 0; k < rgb.data.size(); ++k) rgb.data[k] = 0.25f + 0.5f * static_cast<float>(k % 3) / 2;
  for (std::size_t k = 0; k < rgba.data.size(); ++k) rgba.data[k] = k % 4 == 3 ? 1.0f : 0.5f;
  const Eigen::Vector3d c(0, 0, 0);
  std::vector<std::string> frames;
  const auto eyes = ring(c, 9);
  for (int i = 0; i < 9; ++i) {
    const std::string name = "images/frame_" + std::to_string(i);
    write_image(d / (name + ".jpg"), rgb);
    // nerfstudio: intrinsics per frame, file names with their extension; some frames without it.
    frames.push_back(
        frame_json(i % 2 ? name + ".jpg" : name, eyes[static_cast<std::size_t>(i)], c,
                   R"("fl_x": )" + std::to_string(18 + i) + R"(, "fl_y": 19, "cx": 10, "cy": 5, "w": 20, "h": 10, )"));
  }
  test::write_text(
      d / "transforms.json",
      "{" + std::string(R"("camera_model": "OPENCV", "k1": 0, "k2": 0, "p1": 0, "p2": 0, "frames": [)") +
          [&] {
            std::string s;
            for (std::size_t k = 0; k < frames.size(); ++k) s += (k ? "," : "") + frames[k];
            return s;
          }() +
          "]}");
  const NerfTransforms t = read_nerf_transforms(d / "transforms.json");
  REQUIRE(t.frames.size() == 9);
  CHECK(t.frames[4].camera.fx == 22);
  CHECK(t.frames[4].camera.fy == 19);
  CHECK(t.frames[4].image.extension() == ".jpg");
  const Dataset ds = read_nerf_dataset(d / "transforms.json");
  CHECK(ds.images[0].channels == 3);  // JPEG: opaque, its background is what it shows
  CHECK(ds.bounds.rule == "cameras");
  CHECK(share_of_rays_crossing(ds, ds.box_lo, ds.box_hi) == 1.0);
  // Holdout every:4 of 9 sorted frames: 0, 4, 8 for testing.
  const FrameSplit s = holdout_split(t.frames, 4, "t.json");
  REQUIRE(s.test.size() == 3);
  CHECK(s.train.size() == 6);
  CHECK(s.test[1].image.filename() == "frame_4.jpg");
  CHECK_THROWS_WITH(holdout_split(t.frames, 1, "t.json"), Catch::Contains("every:N needs N >= 2"));
  CHECK_THROWS_WITH(holdout_split({t.frames[0]}, 8, "t.json"),
                    Catch::Contains("t.json: --holdout every:8 of its 1 frames leaves an empty training split"));
  // Top-level intrinsics, an image size read from the file when w/h are missing.
  write_image(d / "images/rgba.png", rgba);
  test::write_text(d / "png.json",
                   transforms_json({frame_json("images/rgba", eyes[0], c), frame_json("images/rgba.png", eyes[1], c)},
                                   R"("camera_angle_x": 0.9)"));
  const NerfTransforms p = read_nerf_transforms(d / "png.json");
  CHECK(p.frames[0].camera.width == 12);
  CHECK(p.frames[0].camera.fx == Approx(6 / std::tan(0.45)));
  CHECK(read_frames(p.frames, "png.json").images[1].channels == 4);
}

TEST_CASE("dataset errors name the file, the frame and what is wrong", "[radiance][bounds][dataset][errors]") {
  test::TempDir d;
  const Eigen::Vector3d c(0, 0, 0);
  const auto eyes = ring(c, 2);
  test::write_text(d / "k1.json", transforms_json({frame_json("a.png", eyes[0], c, R"("k1": 0.03, )")}));
  CHECK_THROWS_WITH(read_nerf_transforms(d / "k1.json"),
                    Catch::Contains("k1.json: frame 0: lens distortion ('k1' = 0.03) is not supported"));
  test::write_text(d / "fish.json",
                   transforms_json({frame_json("a.png", eyes[0], c)},
                                   R"("camera_model": "OPENCV_FISHEYE", "camera_angle_x": 0.7, "w": 16, "h": 16)"));
  CHECK_THROWS_WITH(read_nerf_transforms(d / "fish.json"), Catch::Contains("OPENCV_FISHEYE is not a pinhole camera"));
  test::write_text(d / "nofocal.json", transforms_json({frame_json("a.png", eyes[0], c)}, R"("w": 16, "h": 16)"));
  CHECK_THROWS_WITH(read_nerf_transforms(d / "nofocal.json"),
                    Catch::Contains("nofocal.json: frame 0: no focal length"));
  test::write_text(d / "missing.json",
                   transforms_json({frame_json("nowhere/a", eyes[0], c), frame_json("nowhere/b", eyes[1], c)}));
  CHECK_THROWS_WITH(read_nerf_dataset(d / "missing.json"), Catch::Contains("missing.json: image") &&
                                                               Catch::Contains("nowhere/a") &&
                                                               Catch::Contains("not found"));
  write_image(d / "small.png", Image(8, 8, 3));
  test::write_text(d / "size.json",
                   transforms_json({frame_json("small.png", eyes[0], c), frame_json("small.png", eyes[1], c)}));
  CHECK_THROWS_WITH(read_nerf_dataset(d / "size.json"),
                    Catch::Contains("small.png: image is 8x8, ") && Catch::Contains("size.json says 16x16"));
  test::write_text(d / "empty.json", R"({"camera_angle_x": 0.7, "frames": []})");
  CHECK_THROWS_WITH(read_nerf_dataset(d / "empty.json"), Catch::Contains("empty.json: no frames"));
  test::write_text(d / "scale.json", transforms_json({frame_json("a.png", eyes[0], c)},
                                                     R"("camera_angle_x": 0.7, "w": 16, "h": 16, "scale": -1)"));
  CHECK_THROWS_WITH(read_nerf_transforms(d / "scale.json"), Catch::Contains("'scale' must be positive"));
  test::write_text(d / "aabb.json", transforms_json({frame_json("a.png", eyes[0], c)},
                                                    R"("camera_angle_x": 0.7, "w": 16, "h": 16, "aabb_scale": 256)"));
  CHECK_THROWS_WITH(read_nerf_transforms(d / "aabb.json"), Catch::Contains("'aabb_scale' must be in 1..128"));
}
