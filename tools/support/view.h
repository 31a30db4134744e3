#pragma once
// What the rendering tools share: the orbit view options (--width --height --fov --elevation
// --up) and --threads, declared once; unique frame names per camera; before/after rendering of
// two states of a scene into before/, after/ and side-by-side sheets.
#include <sd/core/image/image.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace sd::tools {

/// Orbit framing given on the command line. Defaults are the tool's: set them before add_view_options.
struct ViewOptions {
  int width = 512, height = 512;
  double fov = 50.0, elevation = 20.0;  ///< degrees
  std::string up = "y";                 ///< x, y, z, -x, -y, -z
};

/// Declares --width, --height, --fov, --elevation and --up (with the same ranges in every tool).
void add_view_options(CLI::App& app, ViewOptions& view);

/// OrbitOptions for `count` views of `view` (the up axis parsed; throws InvalidInput naming --up).
OrbitOptions orbit_options(const ViewOptions& view, int count);

/// Declares --threads (0: all).
void add_threads_option(CLI::App& app, int& threads);

/// Mip-splatting's antialiased opacity (RasterOptions::antialiased), from the first source that
/// says: the command line (--antialiased / --no-antialiased), an edit file's "render":
/// {"antialiased": …}, the scene's `comment SplatRenderMode: mip`, else the tool's default.
struct AntialiasFlags {
  bool on = false, off = false;
};
struct AntialiasChoice {
  bool antialiased = false;
  std::string source;  ///< "command line", "edit file", "scene comment" or "default"
  nlohmann::json json() const { return {{"antialiased", antialiased}, {"decided_by", source}}; }
};
/// Declares --antialiased and --no-antialiased (each excluding the other).
void add_antialias_options(CLI::App& app, AntialiasFlags& flags);
AntialiasChoice choose_antialiasing(const AntialiasFlags& flags, std::optional<bool> from_edit, const Gaussians& scene,
                                    bool fallback = false);

/// Limits TBB's worker threads to `threads` while alive (no limit for 0).
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads);
  ~ThreadLimit();

 private:
  std::unique_ptr<tbb::global_control> control_;
};


/// Memory that can be allocated without swapping (MemAvailable of /proc/meminfo, else the
/// physical memory), in bytes.
double available_memory_bytes();

/// Refuses, before any rendering, a camera whose image would need more memory than is available
/// (about `bytes_per_pixel` per pixel for the render buffers and the image): one line naming
/// `what` (the camera file, or "--width/--height"), the camera, the size and both amounts.
void check_image_memory(const std::vector<Camera>& cameras, const std::string& what, double bytes_per_pixel = 64);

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
nlohmann::json render_before_after(const ViewRenderer& render, const std::vector<Camera>& cameras, const std::filesystem::path& dir,
                                   bool quiet);


/// Renders frames [first, last) of an animation from every camera into frame_path() (paths.h): for each
/// frame, prepare(k) once (builds that frame's edit) returns the renderer of its views. Returns
/// one JSON object per frame: its number and files.
using FrameRenderer = std::function<Image(const Camera& camera)>;
nlohmann::json render_frames(const std::function<FrameRenderer(int frame)>& prepare, const std::vector<Camera>& cameras,
                             const std::filesystem::path& dir, int first, int last, bool quiet);

}  // namespace sd::tools
