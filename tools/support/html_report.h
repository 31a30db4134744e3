#pragma once
// The interactive before/after page (`--html report.html`): one offline HTML file with the
// before/after images under a slider, the report's figures, and a 3D view of both scenes (the
// cage as a wireframe) drawn by an npm viewer (@mkkellogg/gaussian-splats-3d on three.js),
// inlined from the bundle scripts/install-deps.sh --with-node-tools builds. Everything the page
// shows is inside it (images and scenes as base64), so it opens from file:// without a network.
#include <sd/core/mesh/mesh.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace sd::tools {

struct HtmlPage {
  std::string title;
  nlohmann::json figures;  ///< the tool's report (shown as a table)
  nlohmann::json views;    ///< render_before_after's list (name, before, after image paths)
  const Gaussians* before = nullptr;
  const Gaussians* after = nullptr;
  std::vector<Mesh> cages_before, cages_after;  ///< wireframes over the two views (rest, target)
  const Camera* camera = nullptr;               ///< the 3D views' starting camera (the first render view)
  long max_gaussians = 500000;                  ///< larger scenes are thinned (every k-th Gaussian) for the page
  std::string no_3d_reason;                     ///< shown instead of the 3D view when there are no splat scenes
};

/// The viewer bundle: $SD_VIEWER_BUNDLE, else the one install-deps built in the source tree, else
/// an installed copy (share/splatdeform beside the tool's bin/). Empty when there is none.
std::filesystem::path viewer_bundle();

/// Writes the page (atomic). Without a viewer bundle the page keeps the images and figures and
/// says how to get the 3D view; `note` then says so for the terminal. Returns the page's size.
std::uintmax_t write_html_page(const std::filesystem::path& path, const HtmlPage& page, std::string& note);

}  // namespace sd::tools
