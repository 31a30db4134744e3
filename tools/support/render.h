#pragma once
// Before/after rendering of two states of a scene into before/, after/ and side-by-side sheets
// (names and paths from paths.h), cage wireframes over the images, animation frames.
#include <sd/core/image/image.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

namespace sd::tools {

/// Renders `before` and `after` from every camera into view_paths(dir, name) (paths.h: the before
/// and after images and the side-by-side sheet), with a progress bar. Returns one
/// JSON object per view: name, the three files, the mean absolute pixel change (in [0, 1]) and the
/// covered pixel counts before and after.
/// With `cages` (rest, edited; e.g. --cage-overlay) each view's before image gets the first's
/// wireframe and its after image the second's (draw_wireframe), the sheets too.
nlohmann::json render_before_after(const Gaussians& before, const Gaussians& after, const std::vector<Camera>& cameras,
                                   const std::filesystem::path& dir, const RasterOptions& options, bool quiet,
                                   const std::vector<std::pair<Mesh, Mesh>>& cages = {});

/// Draws the edges of `mesh` seen by `camera` into `image` (RGB) in `rgb`, one pixel wide; the
/// part of an edge in front of the 0.2 near plane only. Returns the pixels drawn.
std::size_t draw_wireframe(Image& image, const Mesh& mesh, const Camera& camera, const std::array<float, 3>& rgb);

/// The same for any renderer: render(camera, after, covered) returns the view before (after =
/// false) or after the edit and sets `covered` to its covered pixel count.
using ViewRenderer = std::function<Image(const Camera& camera, bool after, std::uint64_t& covered)>;
nlohmann::json render_before_after(const ViewRenderer& render, const std::vector<Camera>& cameras,
                                   const std::filesystem::path& dir, bool quiet);

/// Renders frames [first, last) of an animation from every camera into frame_path() (paths.h): for each
/// frame, prepare(k) once (builds that frame's edit) returns the renderer of its views. Returns
/// one JSON object per frame: its number and files.
using FrameRenderer = std::function<Image(const Camera& camera)>;
nlohmann::json render_frames(const std::function<FrameRenderer(int frame)>& prepare, const std::vector<Camera>& cameras,
                             const std::filesystem::path& dir, int first, int last, bool quiet);

}  // namespace sd::tools
