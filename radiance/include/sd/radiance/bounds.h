#pragma once
/// \file The scene box a radiance field covers, chosen from the data.
///
/// Rules, in order ("auto"):
///  1. `sd_box` of the transforms file (what `nerfdata` writes);
///  2. instant-ngp's keys `scale`, `offset`, `aabb`, `aabb_scale` when any is present, applied as
///     instant-ngp does (see InstantNgpKeys): the box is the world region that instant-ngp's
///     unit cube covers, [(0.5 − offset)/scale ± 0.5/scale] per axis, and `aabb_scale` > 1 asks for
///     an outer region (aabb_scale times larger) around it;
///  3. the cameras: the point closest to all optical axes (least squares, the "focus point" of
///     instant-ngp's colmap2nerf) as centre, and as half-size the 90th percentile over the cameras
///     of depth·tan(half field of view), i.e. how much of the scene a camera at that distance
///     frames. Cameras that do not look at a common region are refused with a clear error.
/// A box can also be refined from where a short warm-up run accumulates density (`refine_box`).
#include <sd/splat/camera.h>

#include <array>
#include <string>
#include <vector>

namespace sd {

struct Dataset;

/// Where the box came from, the box, and what was found on the way (for reports).
struct SceneBox {
  std::array<float, 3> lo{}, hi{};
  std::string rule;    ///< "--box", "sd_box", "instant-ngp", "cameras" or "data"
  std::string reason;  ///< one sentence: why this box
  /// An outer region beyond the box is wanted: instant-ngp's aabb_scale > 1, or cameras inside the box.
  bool wants_outer = false;
  double aabb_scale = 1;   ///< instant-ngp's, when the file gives one
  int cameras_inside = 0;  ///< camera centres inside the box
  // The camera estimate, when it was made:
  std::array<double, 3> focus{};  ///< point closest to the optical axes
  int cameras_seeing_focus = 0, cameras = 0;
};

/// The box of instant-ngp's keys; `where` names the file in errors.
SceneBox box_from_instant_ngp(const InstantNgpKeys& keys);
/// The box estimated from the cameras (rule 3). Throws InvalidInput (prefixed with `where`) when
/// they do not look at a common region: fewer than 2 cameras, optical axes (nearly) parallel, or
/// the point closest to the axes in front of and inside the image of fewer than half of them.
SceneBox box_from_cameras(const std::vector<Camera>& cameras, const std::string& where);

/// Which rules may give the box: all in order ("auto"), only the file's keys ("file", an error
/// when it has none), or only the cameras ("cameras"). "data" = the automatic box refined after a
/// warm-up, which the trainer does (see refine_box).
enum class BoxSource { Auto, File, Cameras, Data };
/// Parses "auto", "file", "cameras", "data"; throws InvalidInput otherwise.
BoxSource parse_box_source(const std::string& text);
SceneBox choose_scene_box(const NerfTransforms& transforms, BoxSource source, const std::string& where);
/// A box given by hand (rule "--box"), with the cameras noted as note_cameras does; throws
/// InvalidInput unless lo < hi on every axis.
SceneBox given_box(const std::array<float, 3>& lo, const std::array<float, 3>& hi, const std::vector<Camera>& cameras);
/// Notes the cameras in `b`: how many, how many inside it, and wants_outer when some are inside a
/// box that did not come from them.
void note_cameras(SceneBox& b, const std::vector<Camera>& cameras);

/// Share of the dataset's rays (every `stride`-th pixel) that cross the box; with alpha images,
/// of the foreground rays (alpha ≥ 0.5) only, else of all.
double share_of_rays_crossing(const Dataset& data, const std::array<float, 3>& lo, const std::array<float, 3>& hi,
                              int stride = 4);

/// Camera centres inside the box.
int cameras_inside(const std::vector<Camera>& cameras, const std::array<float, 3>& lo, const std::array<float, 3>& hi);

}  // namespace sd
