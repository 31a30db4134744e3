#include <sd/core/error.h>
#include <sd/radiance/bounds.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/volume.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace sd {

int cameras_inside(const std::vector<Camera>& cameras, const std::array<float, 3>& lo, const std::array<float, 3>& hi) {
  int n = 0;
  for (const Camera& c : cameras) {
    const Eigen::Vector3d p = c.centre();
    bool in = true;
    for (int k = 0; k < 3; ++k)
      in = in && p(k) >= lo[static_cast<std::size_t>(k)] && p(k) <= hi[static_cast<std::size_t>(k)];
    n += in;
  }
  return n;
}

void note_cameras(SceneBox& b, const std::vector<Camera>& cams) {
  b.cameras = static_cast<int>(cams.size());
  b.cameras_inside = cameras_inside(cams, b.lo, b.hi);
  // Cameras inside a box the file or the user gives look out at a scene that surrounds them: it is
  // unbounded. (A box estimated from the cameras lies in front of them by construction; a near
  // camera may sit in its corner without the scene surrounding it.)
  if (b.cameras_inside > 0 && b.rule != "cameras") b.wants_outer = true;
}

SceneBox box_from_instant_ngp(const InstantNgpKeys& keys) {
  // instant-ngp (nerf_loader.cu): defaults scale 0.33, offset 0.5; "aabb" overrides both with an
  // isotropic fit of that box into the unit cube.
  double scale = keys.scale.value_or(0.33);
  std::array<double, 3> offset = keys.offset.value_or(std::array<double, 3>{0.5, 0.5, 0.5});
  if (keys.aabb) {
    const auto& a = *keys.aabb;
    const double length = std::max({1e-6, double(a[3]) - a[0], double(a[4]) - a[1], double(a[5]) - a[2]});
    scale = 1 / length;
    for (std::size_t k = 0; k < 3; ++k) offset[k] = 0.5 - 0.5 * (double(a[k]) + a[k + 3]) * scale;
  }
  SceneBox b;
  b.rule = "instant-ngp";
  b.aabb_scale = keys.aabb_scale.value_or(1.0);
  // x_ngp = cycle(p·scale + offset): the unit cube [0, 1]³ (symmetric under the axis cycle) is
  // p ∈ [(0 − offset)/scale, (1 − offset)/scale] per axis of the file's world.
  for (std::size_t k = 0; k < 3; ++k) {
    b.lo[k] = static_cast<float>((0.0 - offset[k]) / scale);
    b.hi[k] = static_cast<float>((1.0 - offset[k]) / scale);
  }
  b.wants_outer = b.aabb_scale > 1;
  std::ostringstream r;
  r << "instant-ngp keys (scale " << scale << ", offset " << offset[0] << "," << offset[1] << "," << offset[2];
  if (keys.aabb) r << " from 'aabb'";
  r << ", aabb_scale " << b.aabb_scale << "): instant-ngp's unit cube";
  if (b.wants_outer) r << ", with an outer region for its aabb_scale";
  b.reason = r.str();
  return b;
}

SceneBox box_from_cameras(const std::vector<Camera>& cams, const std::string& where) {
  const std::string advice = "; give the scene box with --box x0,y0,z0,x1,y1,z1";
  if (cams.size() < 2) throw InvalidInput(where + ": cannot place the scene box from fewer than 2 cameras" + advice);
  // min_p Σ |(I − d dᵀ)(p − c)|² → (Σ I − d dᵀ) p = Σ (I − d dᵀ) c.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const Camera& c : cams) {
    const Eigen::Vector3d d = c.camera_to_world().col(2).normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P, rhs += P * c.centre();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  // Parallel axes leave A singular along them (a forward-facing capture): no common point.
  if (!(eig.eigenvalues()(0) > 1e-3 * static_cast<double>(cams.size())))
    throw InvalidInput(
        where + ": the cameras' optical axes are (nearly) parallel, so they do not look at a common region" + advice);
  const Eigen::Vector3d focus = A.ldlt().solve(rhs);
  SceneBox b;
  b.rule = "cameras";
  b.cameras = static_cast<int>(cams.size());
  for (int k = 0; k < 3; ++k) b.focus[static_cast<std::size_t>(k)] = focus(k);
  std::vector<double> reach;
  for (const Camera& c : cams) {
    double depth;
    const Eigen::Vector2d uv = c.project(focus, &depth);
    if (!(depth > 0) || uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > c.width - 0.5 || uv.y() > c.height - 0.5) continue;
    ++b.cameras_seeing_focus;
    // Half the field of view along the wider side: what a camera at this depth frames.
    const double half = std::max(std::max(c.cx, c.width - c.cx) / c.fx, std::max(c.cy, c.height - c.cy) / c.fy);
    reach.push_back(depth * half);
  }
  if (2 * b.cameras_seeing_focus < b.cameras || b.cameras_seeing_focus < 2) {
    char msg[300];
    std::snprintf(
        msg, sizeof msg,
        ": the cameras do not look at a common region (the point closest to their optical axes, (%.4g, %.4g, %.4g), is "
        "in view of only %d of %d cameras)",
        focus.x(), focus.y(), focus.z(), b.cameras_seeing_focus, b.cameras);
    throw InvalidInput(where + msg + advice);
  }
  std::sort(reach.begin(), reach.end());
  const double r = reach[static_cast<std::size_t>(0.9 * static_cast<double>(reach.size() - 1) + 0.5)];
  for (std::size_t k = 0; k < 3; ++k)
    b.lo[k] = static_cast<float>(focus(static_cast<int>(k)) - r),
    b.hi[k] = static_cast<float>(focus(static_cast<int>(k)) + r);
  char msg[300];
  std::snprintf(msg, sizeof msg,
                "estimated from the %d cameras: centred on the point closest to their optical axes (in view of %d), "
                "half-size %.4g "
                "(what the cameras frame at that distance, 90th percentile)",
                b.cameras, b.cameras_seeing_focus, r);
  b.reason = msg;
  return b;
}

BoxSource parse_box_source(const std::string& text) {
  if (text == "auto") return BoxSource::Auto;
  if (text == "file") return BoxSource::File;
  if (text == "cameras") return BoxSource::Cameras;
  if (text == "data") return BoxSource::Data;
  throw InvalidInput("--box-from must be auto, file, cameras or data, not '" + text + "'");
}

SceneBox choose_scene_box(const NerfTransforms& t, BoxSource source, const std::string& where) {
  std::vector<Camera> cams;
  for (const NerfFrame& f : t.frames) cams.push_back(f.camera);
  SceneBox b;
  if (source != BoxSource::Cameras && t.box) {
    b.rule = "sd_box";
    for (std::size_t k = 0; k < 3; ++k) b.lo[k] = (*t.box)[k], b.hi[k] = (*t.box)[k + 3];
    b.reason = "the file's sd_box";
  } else if (source != BoxSource::Cameras && t.ngp.any()) {
    b = box_from_instant_ngp(t.ngp);
  } else if (source == BoxSource::File) {
    throw InvalidInput(
        where + ": --box-from file, but the file has neither 'sd_box' nor instant-ngp's scale/offset/aabb/aabb_scale");
  } else {
    b = box_from_cameras(cams, where);
  }
  note_cameras(b, cams);
  return b;
}

SceneBox given_box(const std::array<float, 3>& lo, const std::array<float, 3>& hi, const std::vector<Camera>& cameras) {
  for (std::size_t k = 0; k < 3; ++k)
    if (!(hi[k] > lo[k]) || !std::isfinite(lo[k]) || !std::isfinite(hi[k]))
      throw InvalidInput("--box: the upper corner must exceed the lower on every axis");
  SceneBox b;
  b.rule = "--box";
  b.reason = "given with --box";
  b.lo = lo, b.hi = hi;
  note_cameras(b, cameras);
  return b;
}

double share_of_rays_crossing(const Dataset& data, const std::array<float, 3>& lo, const std::array<float, 3>& hi,
                              int stride) {
  std::size_t rays = 0, crossing = 0;
  stride = std::max(1, stride);
  for (std::size_t i = 0; i < data.cameras.size(); ++i) {
    const Camera& c = data.cameras[i];
    const Image& im = data.images[i];
    for (int y = stride / 2; y < c.height; y += stride)
      for (int x = stride / 2; x < c.width; x += stride) {
        if (im.channels == 4 && im.at(x, y, 3) < 0.5f) continue;
        float o[3], d[3], t0, t1;
        camera_ray(c, x, y, o, d);
        ++rays;
        crossing += clip_ray_box(o, d, lo.data(), hi.data(), t0, t1) && t1 > t0;
      }
  }
  return rays ? static_cast<double>(crossing) / static_cast<double>(rays) : 0.0;
}

}  // namespace sd
