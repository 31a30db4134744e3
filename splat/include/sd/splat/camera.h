#pragma once
/// \file Pinhole cameras and camera files.
///
/// Conventions ([cameras]):
///  - Camera frame: x right, y down, z forward (OpenCV/COLMAP, as the INRIA 3DGS code).
///  - `R`, `t` map world to camera: x_cam = R·x_world + t; the camera centre is −Rᵀt.
///  - Intrinsics in pixels with pixel (i, j) covering [i, i+1)×[j, j+1), so the image centre is
///    (W/2, H/2) (gsplat/OpenCV). The rasterizer puts pixel centres at integer coordinates:
///    u = fx·x/z + cx − 0.5, which for cx = W/2 is exactly the INRIA rasterizer's
///    fx·x/z + (W−1)/2.
///  - INRIA `cameras.json`: list of {id, img_name, width, height, position, rotation, fx, fy};
///    `rotation` is camera-to-world (its columns are the camera axes in world), `position` the
///    camera centre. Principal point at the image centre; we also write/read optional "cx","cy"
///    when it is not.
///  - NeRF `transforms*.json`: `transform_matrix` is camera-to-world in OpenGL axes (x right,
///    y up, looking down −z); converting negates the camera y and z axes.
#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace sd {

/// A pinhole camera: intrinsics, world-to-camera pose (OpenCV axes) and an image size and name.
struct Camera {
  std::string name;  ///< image name (INRIA img_name, or file_path for NeRF frames)
  int id = 0;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< world → camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< world → camera translation

  Eigen::Vector3d centre() const { return -R.transpose() * t; }
  /// Camera-to-world rotation (columns: camera x, y, z axes in world coordinates).
  Eigen::Matrix3d camera_to_world() const { return R.transpose(); }
  /// Sets R and t from a camera centre and a camera-to-world rotation.
  void set_pose(const Eigen::Vector3d& centre, const Eigen::Matrix3d& cam_to_world);
  /// Pixel coordinates (u, v), pixel centres at integers, of a world point; z in `depth`.
  Eigen::Vector2d project(const Eigen::Vector3d& world, double* depth = nullptr) const;
  /// Throws InvalidInput (prefixed with `what`) if sizes or focal lengths are not positive and finite.
  void validate(const std::string& what) const;
};

/// Reads INRIA cameras.json. Throws InvalidInput naming the file and the camera entry.
std::vector<Camera> read_cameras_json(const std::filesystem::path& path);
/// Writes INRIA cameras.json (atomic).
void write_cameras_json(const std::filesystem::path& path, const std::vector<Camera>& cameras);

/// One frame of a NeRF dataset.
struct NerfFrame {
  Camera camera;
  std::filesystem::path image;  ///< resolved image path (extension added when the file has none)
};
/// instant-ngp's scene keys of a transforms file, as written (absent ones stay empty). instant-ngp
/// maps a world point p to x = (p·scale + offset) with the axes cycled (x, y, z ← y, z, x) and
/// renders [0.5 − aabb_scale/2, 0.5 + aabb_scale/2]³ of that space; `aabb` [[lo],[hi]] (world)
/// sets scale = 1/longest side and offset = 0.5 − centre·scale. Defaults: scale 0.33, offset 0.5,
/// aabb_scale 1 (instant-ngp's nerf_loader).
struct InstantNgpKeys {
  std::optional<double> scale, aabb_scale;
  std::optional<std::array<double, 3>> offset;
  std::optional<std::array<float, 6>> aabb;
  bool any() const { return scale || aabb_scale || offset || aabb; }
};
/// A NeRF dataset's transforms file: its frames, the scene box "sd_box" when it has one, and
/// instant-ngp's scene keys.
struct NerfTransforms {
  std::vector<NerfFrame> frames;
  std::optional<std::array<float, 6>> box;  ///< lo x, y, z, hi x, y, z
  InstantNgpKeys ngp;
};
/// Reads a NeRF-synthetic / instant-ngp / nerfstudio `transforms*.json`. Intrinsics (`w`, `h`,
/// `fl_x`, `fl_y`, `cx`, `cy`, `camera_angle_x/y`, `x_fov/y_fov`) come from the frame when it has
/// them, else from the top level (as nerfstudio and instant-ngp write them); image sizes from the
/// image file when neither gives `w`/`h`. `file_path` may lack its extension (.png, .jpg, .jpeg,
/// .exr are tried) and use backslashes. Non-zero lens distortion (k1 k2 k3 k4 p1 p2) and fisheye
/// camera models are refused. Throws InvalidInput naming the file and the frame (or "sd_box" when
/// it is not [[x,y,z],[x,y,z]] with lo < hi).
NerfTransforms read_nerf_transforms(const std::filesystem::path& path);

/// Writes a NeRF-synthetic `transforms*.json` (atomic): camera_angle_x, w, h, fl_x, fl_y, cx, cy
/// of the first camera (all must share them) and one frame per camera with `file_paths[i]` and
/// its camera-to-world matrix in OpenGL axes; `box` (lo, hi), when given, as "sd_box".
/// Throws InvalidInput when cameras differ in intrinsics.
void write_nerf_transforms(const std::filesystem::path& path, const std::vector<Camera>& cameras,
                           const std::vector<std::string>& file_paths, const std::array<float, 6>* box = nullptr);

/// An orbit of cameras around a point cloud: count, image size, field of view, elevation, up axis.
struct OrbitOptions {
  int count = 24;
  int width = 800, height = 800;
  double fov_x_deg = 50.0;      ///< horizontal field of view (narrowed for scenes small next to the near plane)
  double elevation_deg = 20.0;  ///< above the orbit plane
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();  ///< world up (INRIA/COLMAP scenes are often −Y up)
  double percentile = 0.02;                       ///< robust bounds: the [p, 1−p] quantile box of the means per axis
  double margin = 1.15;                           ///< extra distance factor so the bounds fit in the frame
  double near_plane = 0.2;                        ///< keep the robust bounds this far in front of every camera
};

/// Cameras from a camera file: a NeRF transforms*.json (read_nerf_transforms, by the name
/// "transforms…") or an INRIA cameras.json. Throws InvalidInput for a file with no cameras.
std::vector<Camera> read_camera_file(const std::filesystem::path& path);

/// Cameras on a circle around the robust centre of `points` (N×3), looking at it, evenly spaced
/// in azimuth, named orbit_000, orbit_001, … The distance makes the robust bounding sphere fit
/// the narrower field of view and keeps it entirely beyond the near plane.
std::vector<Camera> orbit_cameras(
    const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>& points,
    const OrbitOptions& options);

/// The name orbit_cameras gives view k: "orbit_000", "orbit_001", …
std::string orbit_camera_name(int k);

/// Rotation whose columns are the camera axes (right, down, forward) for a camera at `eye`
/// looking at `target` with world up `up`.
Eigen::Matrix3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

}  // namespace sd
