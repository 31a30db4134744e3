#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/json.h>
#include <sd/core/parse.h>
#include <sd/splat/camera.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

namespace sd {
namespace fs = std::filesystem;
using nlohmann::json;

void Camera::set_pose(const Eigen::Vector3d& c, const Eigen::Matrix3d& c2w) {
  R = c2w.transpose();
  t = -R * c;
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& world, double* depth) const {
  const Eigen::Vector3d p = R * world + t;
  if (depth) *depth = p.z();
  return {fx * p.x() / p.z() + cx - 0.5, fy * p.y() / p.z() + cy - 0.5};
}

void Camera::validate(const std::string& what) const {
  if (width <= 0 || height <= 0 || width > 65536 || height > 65536)
    throw InvalidInput(what + ": image size " + std::to_string(width) + "x" + std::to_string(height) + " is not valid");
  if (!(fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy)))
    throw InvalidInput(what + ": focal lengths must be positive and finite");
  if (!R.allFinite() || !t.allFinite()) throw InvalidInput(what + ": pose has NaN/Inf");
  if (std::abs(R.determinant() - 1.0) > 1e-3 || (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    throw InvalidInput(what + ": rotation is not orthonormal");
}

Eigen::Matrix3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d f = (target - eye).normalized();
  Eigen::Vector3d right = f.cross(up);
  if (right.norm() < 1e-9) right = f.cross(std::abs(f.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ());
  right.normalize();
  const Eigen::Vector3d down = f.cross(right);
  Eigen::Matrix3d c2w;
  c2w.col(0) = right;
  c2w.col(1) = down;
  c2w.col(2) = f;
  return c2w;
}

namespace {
// A camera's name becomes an output file's name: a NUL (which would cut the path short) or another
// control character in it is refused, naming the camera.
std::string checked_name(std::string name, const std::string& where) {
  if (has_control_character(name))
    throw InvalidInput(where + ": the image name '" + shown(name) +
                       "' holds a NUL or control character; output files are named after it");
  return name;
}

json parse_json_file(const fs::path& path) { return read_json_file(path); }

double get_number(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number()) throw InvalidInput(where + ": missing or non-numeric '" + key + "'");
  return j[key].get<double>();
}
// An image size: a whole, positive number of pixels within the rasterizer's limit (checked before
// the conversion, so 16.5 or 1e300 never turn into some other size).
int get_pixels(const json& j, const char* key, const std::string& where) {
  const double v = get_number(j, key, where);
  if (!(v >= 1 && v <= 65536) || v != std::floor(v))
    throw InvalidInput(where + ": '" + key + "' " + j[key].dump() + " is not a whole number of pixels in [1, 65536]");
  return static_cast<int>(v);
}
}  // namespace

std::vector<Camera> read_cameras_json(const fs::path& path) {
  const json root = parse_json_file(path);
  if (!root.is_array()) throw InvalidInput(path.string() + ": expected a JSON list of cameras");
  std::vector<Camera> cams;
  for (std::size_t k = 0; k < root.size(); ++k) {
    const json& j = root[k];
    const std::string where = path.string() + ": camera " + std::to_string(k);
    if (!j.is_object()) throw InvalidInput(where + ": not an object");
    Camera c;
    c.id = j.contains("id") && j["id"].is_number_integer() ? j["id"].get<int>() : static_cast<int>(k);
    c.name = j.contains("img_name") && j["img_name"].is_string() ? checked_name(j["img_name"].get<std::string>(), where)
                                                                 : "camera_" + std::to_string(k);
    c.width = get_pixels(j, "width", where);
    c.height = get_pixels(j, "height", where);
    c.fx = get_number(j, "fx", where);
    c.fy = get_number(j, "fy", where);
    c.cx = j.contains("cx") ? get_number(j, "cx", where) : c.width / 2.0;
    c.cy = j.contains("cy") ? get_number(j, "cy", where) : c.height / 2.0;
    if (!j.contains("position") || !j["position"].is_array() || j["position"].size() != 3)
      throw InvalidInput(where + ": 'position' must be a list of 3 numbers");
    if (!j.contains("rotation") || !j["rotation"].is_array() || j["rotation"].size() != 3)
      throw InvalidInput(where + ": 'rotation' must be a 3x3 list");
    Eigen::Vector3d pos;
    Eigen::Matrix3d rot;
    for (int r = 0; r < 3; ++r) {
      if (!j["position"][r].is_number()) throw InvalidInput(where + ": 'position' must be numeric");
      pos(r) = j["position"][r].get<double>();
      const json& row = j["rotation"][r];
      if (!row.is_array() || row.size() != 3) throw InvalidInput(where + ": 'rotation' must be a 3x3 list");
      for (int q = 0; q < 3; ++q) {
        if (!row[q].is_number()) throw InvalidInput(where + ": 'rotation' must be numeric");
        rot(r, q) = row[q].get<double>();
      }
    }
    c.set_pose(pos, rot);
    c.validate(where);
    cams.push_back(std::move(c));
  }
  return cams;
}

void write_cameras_json(const fs::path& path, const std::vector<Camera>& cameras) {
  json root = json::array();
  for (const Camera& c : cameras) {
    json j;
    j["id"] = c.id;
    j["img_name"] = c.name;
    j["width"] = c.width;
    j["height"] = c.height;
    const Eigen::Vector3d pos = c.centre();
    const Eigen::Matrix3d rot = c.camera_to_world();
    j["position"] = {pos.x(), pos.y(), pos.z()};
    j["rotation"] = json::array();
    for (int r = 0; r < 3; ++r) j["rotation"].push_back({rot(r, 0), rot(r, 1), rot(r, 2)});
    j["fy"] = c.fy;
    j["fx"] = c.fx;
    if (c.cx != c.width / 2.0 || c.cy != c.height / 2.0) {
      j["cx"] = c.cx;
      j["cy"] = c.cy;
    }
    root.push_back(std::move(j));
  }
  write_file_atomic(path, root.dump(1, ' ', false, json::error_handler_t::replace) + "\n");
}

namespace {
// A key of the frame when it has it, else of the file's top level (nerfstudio writes intrinsics
// per frame; instant-ngp lets frames override them).
const json* lookup(const json& root, const json& frame, const char* key) {
  if (frame.contains(key)) return &frame[key];
  if (root.contains(key)) return &root[key];
  return nullptr;
}
double number_of(const json* v, const char* key, const std::string& where) {
  if (!v->is_number()) throw InvalidInput(where + ": '" + key + "' must be a number");
  const double x = v->get<double>();
  if (!std::isfinite(x)) throw InvalidInput(where + ": '" + key + "' must be finite");
  return x;
}
// Focal length along one axis as instant-ngp reads it: x_fov (degrees), else fl_x, else
// camera_angle_x (radians); 0 when none is given.
double focal_along(const json& root, const json& frame, char axis, int pixels, const std::string& where) {
  // (Spelled out: GCC 12 warns falsely on std::string(1, c) + "…".)
  const std::string fov_key = axis == 'x' ? "x_fov" : "y_fov", fl_key = axis == 'x' ? "fl_x" : "fl_y";
  const std::string angle_key = axis == 'x' ? "camera_angle_x" : "camera_angle_y";
  auto from_angle = [&](double radians, const std::string& key) {
    if (!(radians > 0 && radians < M_PI))
      throw InvalidInput(where + ": '" + key +
                         "' must be an angle in (0, pi) radians (0..180 degrees for x_fov/y_fov)");
    return 0.5 * pixels / std::tan(0.5 * radians);
  };
  if (const json* v = lookup(root, frame, fov_key.c_str()))
    return from_angle(number_of(v, fov_key.c_str(), where) * M_PI / 180, fov_key);
  if (const json* v = lookup(root, frame, fl_key.c_str())) return number_of(v, fl_key.c_str(), where);
  if (const json* v = lookup(root, frame, angle_key.c_str()))
    return from_angle(number_of(v, angle_key.c_str(), where), angle_key);
  return 0;
}
}  // namespace

NerfTransforms read_nerf_transforms(const fs::path& path) {
  const json root = parse_json_file(path);
  const std::string where = path.string();
  if (!root.is_object()) throw InvalidInput(where + ": expected a JSON object");
  if (!root.contains("frames") || !root["frames"].is_array()) throw InvalidInput(where + ": missing 'frames' list");
  const fs::path dir = path.parent_path();
  for (const char* key : {"w", "h"})
    if (root.contains(key)) get_pixels(root, key, where);  // checked even when no frame uses it
  std::vector<NerfFrame> frames;
  for (std::size_t k = 0; k < root["frames"].size(); ++k) {
    const json& f = root["frames"][k];
    const std::string fw = where + ": frame " + std::to_string(k);
    if (!f.is_object() || !f.contains("file_path") || !f["file_path"].is_string())
      throw InvalidInput(fw + ": missing 'file_path'");
    if (!f.contains("transform_matrix") || !f["transform_matrix"].is_array() || f["transform_matrix"].size() < 3)
      throw InvalidInput(fw + ": missing 4x4 'transform_matrix'");
    NerfFrame nf;
    std::string fp = f["file_path"].get<std::string>();
    std::replace(fp.begin(), fp.end(), '\\', '/');  // written on Windows
    nf.image = dir / fp;
    // file_path often comes without its extension (NeRF-synthetic "./train/r_0").
    if (nf.image.extension().empty() || !fs::exists(nf.image)) {
      for (const char* ext : {".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG", ".exr"}) {
        fs::path cand = dir / (fp + ext);
        if (fs::exists(cand)) {
          nf.image = cand;
          break;
        }
      }
    }
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    for (int r = 0; r < 3; ++r) {
      const json& row = f["transform_matrix"][r];
      if (!row.is_array() || row.size() != 4) throw InvalidInput(fw + ": 'transform_matrix' rows must have 4 numbers");
      for (int q = 0; q < 4; ++q) {
        if (!row[q].is_number()) throw InvalidInput(fw + ": 'transform_matrix' must be numeric");
        m(r, q) = row[q].get<double>();
      }
    }
    // Image size: the frame's w/h, the file's, or the image's own.
    Camera& c = nf.camera;
    const json* w = lookup(root, f, "w");
    const json* h = lookup(root, f, "h");
    if (w && h) {
      c.width = get_pixels(f.contains("w") ? f : root, "w", f.contains("w") ? fw : where);
      c.height = get_pixels(f.contains("h") ? f : root, "h", f.contains("h") ? fw : where);
    } else {
      if (!fs::exists(nf.image))
        throw InvalidInput(fw + ": no 'w'/'h' given and image " + nf.image.string() + " not found");
      int ch;
      read_image_size(nf.image, c.width, c.height, ch);
    }
    // Lens distortion is not modelled: refused rather than trained as if it were a pinhole.
    for (const char* key : {"k1", "k2", "k3", "k4", "p1", "p2"})
      if (const json* v = lookup(root, f, key); v && number_of(v, key, fw) != 0)
        throw InvalidInput(fw + ": lens distortion ('" + key + "' = " + v->dump() +
                           ") is not supported; undistort the images first (e.g. COLMAP's image_undistorter) and drop "
                           "the coefficients");
    if (const json* v = lookup(root, f, "camera_model"); v && v->is_string()) {
      const std::string model = v->get<std::string>();
      if (model.find("FISHEYE") != std::string::npos || model.find("EQUIRECTANGULAR") != std::string::npos)
        throw InvalidInput(fw + ": camera_model " + model +
                           " is not a pinhole camera; undistort the images to a pinhole model first");
    }
    c.id = static_cast<int>(k);
    c.name = checked_name(fs::path(fp).filename().string(), fw);
    c.fx = focal_along(root, f, 'x', c.width, fw);
    c.fy = focal_along(root, f, 'y', c.height, fw);
    if (c.fx == 0 && c.fy == 0) throw InvalidInput(fw + ": no focal length (give camera_angle_x, fl_x or x_fov)");
    if (c.fx == 0) c.fx = c.fy;
    if (c.fy == 0) c.fy = c.fx;
    const json* cx = lookup(root, f, "cx");
    const json* cy = lookup(root, f, "cy");
    c.cx = cx ? number_of(cx, "cx", fw) : c.width / 2.0;
    c.cy = cy ? number_of(cy, "cy", fw) : c.height / 2.0;
    // OpenGL camera axes (x right, y up, −z forward) → OpenCV (x right, y down, z forward).
    Eigen::Matrix3d c2w = m.topLeftCorner<3, 3>();
    c2w.col(1) = -c2w.col(1);
    c2w.col(2) = -c2w.col(2);
    c.set_pose(m.block<3, 1>(0, 3), c2w);
    c.validate(fw);
    frames.push_back(std::move(nf));
  }
  NerfTransforms t;
  t.frames = std::move(frames);
  auto corners = [&](const char* key) {
    const json& b = root[key];
    auto number = [](const json& v) { return v.is_number(); };
    if (!b.is_array() || b.size() != 2 || !b[0].is_array() || !b[1].is_array() || b[0].size() != 3 ||
        b[1].size() != 3 || !std::all_of(b[0].begin(), b[0].end(), number) ||
        !std::all_of(b[1].begin(), b[1].end(), number))
      throw InvalidInput(where + ": '" + key + "' must be [[x,y,z],[x,y,z]]");
    std::array<float, 6> box{};
    for (std::size_t k = 0; k < 3; ++k) {
      box[k] = b[0][k].get<float>();
      box[k + 3] = b[1][k].get<float>();
      if (!std::isfinite(box[k]) || !std::isfinite(box[k + 3]) || !(box[k + 3] > box[k]))
        throw InvalidInput(where + ": '" + key + "' is empty");
    }
    return box;
  };
  if (root.contains("sd_box")) t.box = corners("sd_box");
  // instant-ngp's scene keys (nerf_loader.cu), kept as written; sd::scene_box applies them.
  if (root.contains("scale")) {
    const double s = number_of(&root["scale"], "scale", where);
    if (!(s > 0)) throw InvalidInput(where + ": 'scale' must be positive");
    t.ngp.scale = s;
  }
  if (root.contains("offset")) {
    const json& o = root["offset"];
    if (o.is_number()) {
      const double v = number_of(&o, "offset", where);
      t.ngp.offset = std::array<double, 3>{v, v, v};
    } else if (o.is_array() && o.size() == 3 &&
               std::all_of(o.begin(), o.end(), [](const json& v) { return v.is_number(); })) {
      std::array<double, 3> v{};
      for (std::size_t k = 0; k < 3; ++k) v[k] = number_of(&o[k], "offset", where);
      t.ngp.offset = v;
    } else {
      throw InvalidInput(where + ": 'offset' must be a number or [x,y,z]");
    }
  }
  if (root.contains("aabb_scale")) {
    const double a = number_of(&root["aabb_scale"], "aabb_scale", where);
    if (!(a >= 1 && a <= 128))
      throw InvalidInput(where + ": 'aabb_scale' must be in 1..128 (instant-ngp's limit), not " +
                         root["aabb_scale"].dump());
    t.ngp.aabb_scale = a;
  }
  if (root.contains("aabb")) t.ngp.aabb = corners("aabb");
  return t;
}

void write_nerf_transforms(const fs::path& path, const std::vector<Camera>& cams,
                           const std::vector<std::string>& file_paths, const std::array<float, 6>* box) {
  if (cams.empty() || cams.size() != file_paths.size())
    throw InvalidInput(path.string() + ": one file path per camera needed");
  const Camera& c0 = cams.front();
  json root;
  root["camera_angle_x"] = 2 * std::atan(0.5 * c0.width / c0.fx);
  root["w"] = c0.width, root["h"] = c0.height;
  root["fl_x"] = c0.fx, root["fl_y"] = c0.fy, root["cx"] = c0.cx, root["cy"] = c0.cy;
  if (box) root["sd_box"] = {{(*box)[0], (*box)[1], (*box)[2]}, {(*box)[3], (*box)[4], (*box)[5]}};
  json frames = json::array();
  for (std::size_t k = 0; k < cams.size(); ++k) {
    const Camera& c = cams[k];
    if (c.width != c0.width || c.height != c0.height || c.fx != c0.fx || c.fy != c0.fy || c.cx != c0.cx ||
        c.cy != c0.cy)
      throw InvalidInput(path.string() + ": all cameras of a transforms file must share their intrinsics");
    // OpenCV (x right, y down, z forward) → OpenGL camera axes (x right, y up, −z forward).
    Eigen::Matrix3d c2w = c.camera_to_world();
    c2w.col(1) = -c2w.col(1);
    c2w.col(2) = -c2w.col(2);
    const Eigen::Vector3d o = c.centre();
    json m = json::array();
    for (int r = 0; r < 3; ++r) m.push_back({c2w(r, 0), c2w(r, 1), c2w(r, 2), o(r)});
    m.push_back({0.0, 0.0, 0.0, 1.0});
    frames.push_back({{"file_path", file_paths[k]}, {"transform_matrix", m}});
  }
  root["frames"] = frames;
  write_file_atomic(path, root.dump(1, ' ', false, json::error_handler_t::replace) + "\n");
}

std::string orbit_camera_name(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "orbit_%03d", k);
  return name;
}

std::vector<Camera> orbit_cameras(
    const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>>& points, const OrbitOptions& o) {
  if (points.rows() == 0) throw InvalidInput("orbit_cameras: the scene is empty");
  if (o.count <= 0 || o.width <= 0 || o.height <= 0)
    throw InvalidInput("orbit_cameras: count, width and height must be positive");
  if (!(o.fov_x_deg > 0 && o.fov_x_deg < 179)) throw InvalidInput("orbit_cameras: fov must be in (0, 179) degrees");
  // Robust box: per-axis quantiles (outlying floaters do not pull the cameras away).
  Eigen::Vector3d lo, hi;
  std::vector<float> col(points.rows());
  for (int a = 0; a < 3; ++a) {
    for (Eigen::Index i = 0; i < points.rows(); ++i) col[i] = points(i, a);
    auto q = [&](double f) {
      const std::size_t k = std::min<std::size_t>(col.size() - 1, static_cast<std::size_t>(f * (col.size() - 1) + 0.5));
      std::nth_element(col.begin(), col.begin() + k, col.end());
      return static_cast<double>(col[k]);
    };
    lo(a) = q(o.percentile);
    hi(a) = q(1.0 - o.percentile);
  }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-6);
  double fx = 0.5 * o.width / std::tan(0.5 * o.fov_x_deg * M_PI / 180.0);
  const double half_fov = std::atan(0.5 * std::min(o.width, o.height) / fx);
  double dist = o.margin * radius / std::sin(half_fov);
  if (dist < radius + 2.0 * o.near_plane) {
    // A scene small next to the near plane: step back to keep it clear of the plane and narrow
    // the field of view so the scene still fills the frame.
    dist = radius + 2.0 * o.near_plane;
    const double half = std::asin(std::min(0.99, o.margin * radius / dist));
    fx = 0.5 * std::min(o.width, o.height) / std::tan(half);
  }
  const Eigen::Vector3d up = o.up.normalized();
  // Orthonormal basis of the orbit plane.
  Eigen::Vector3d e1 =
      up.cross(std::abs(up.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Vector3d e2 = up.cross(e1).normalized();
  const double elev = o.elevation_deg * M_PI / 180.0;
  std::vector<Camera> cams;
  for (int k = 0; k < o.count; ++k) {
    const double az = 2.0 * M_PI * k / o.count;
    const Eigen::Vector3d dir = std::cos(elev) * (std::cos(az) * e2 + std::sin(az) * e1) + std::sin(elev) * up;
    const Eigen::Vector3d eye = centre + dist * dir;
    Camera c;
    c.id = k;
    c.name = orbit_camera_name(k);
    c.width = o.width;
    c.height = o.height;
    c.fx = c.fy = fx;
    c.cx = o.width / 2.0;
    c.cy = o.height / 2.0;
    c.set_pose(eye, look_at(eye, centre, up));
    cams.push_back(std::move(c));
  }
  return cams;
}

std::vector<Camera> read_camera_file(const fs::path& path) {
  std::vector<Camera> cams;
  if (path.filename().string().rfind("transforms", 0) == 0) {
    for (auto& f : read_nerf_transforms(path).frames) cams.push_back(f.camera);
  } else {
    cams = read_cameras_json(path);
  }
  if (cams.empty()) throw InvalidInput(path.string() + ": no cameras");
  return cams;
}

}  // namespace sd
