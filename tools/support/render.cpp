#include "support/render.h"

#include <sd/core/error.h>
#include <sd/core/image/image.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"
#include "support/progress.h"

namespace sd::tools {

nlohmann::json render_before_after(const ViewRenderer& render, const std::vector<Camera>& cams,
                                   const std::filesystem::path& dir, bool quiet) {
  std::filesystem::create_directories(dir / "before");
  std::filesystem::create_directories(dir / "after");
  const std::vector<std::string> names = unique_frame_names(cams);
  nlohmann::json frames = nlohmann::json::array();
  Progress bar("render", cams.size(), quiet, "views");
  for (std::size_t k = 0; k < cams.size(); ++k) {
    const Activity doing("rendering " + names[k] + " (" + std::to_string(cams[k].width) + "x" +
                         std::to_string(cams[k].height) + ")");
    std::uint64_t covered_before = 0, covered_after = 0;
    const Image ib = render(cams[k], false, covered_before), ia = render(cams[k], true, covered_after);
    const ViewPaths out = view_paths(dir, names[k]);
    const std::filesystem::path &fb = out.before, &fa = out.after, &fs = out.sheet;
    write_image(fb, ib);
    write_image(fa, ia);
    write_image(fs, side_by_side({ib, ia}, {"before", "after"}));
    double sum = 0;
    for (std::size_t p = 0; p < ib.data.size(); ++p) sum += std::abs(ia.data[p] - ib.data[p]);
    frames.push_back({{"name", names[k]},
                      {"before", fb.string()},
                      {"after", fa.string()},
                      {"sheet", fs.string()},
                      {"mean_abs_change", ib.data.empty() ? 0.0 : sum / static_cast<double>(ib.data.size())},
                      {"covered_pixels_before", covered_before},
                      {"covered_pixels_after", covered_after}});
    bar.update(k + 1);
  }
  bar.finish();
  return frames;
}

nlohmann::json render_before_after(const Gaussians& before, const Gaussians& after, const std::vector<Camera>& cams,
                                   const std::filesystem::path& dir, const RasterOptions& ro, bool quiet,
                                   const std::vector<std::pair<Mesh, Mesh>>& cages) {
  Rasterizer rasterizer;
  RenderResult out;
  return render_before_after(
      [&](const Camera& c, bool edited, std::uint64_t& covered) {
        rasterizer.render(edited ? after : before, c, ro, out);
        covered = out.stats.covered_pixels;
        Image img = out.rgb_image();
        for (const auto& [rest, edit] : cages) draw_wireframe(img, edited ? edit : rest, c, {1.0f, 0.0f, 1.0f});
        return img;
      },
      cams, dir, quiet);
}

std::size_t draw_wireframe(Image& image, const Mesh& mesh, const Camera& cam, const std::array<float, 3>& rgb) {
  constexpr double kNear = 0.2;
  const std::vector<std::pair<int, int>> edges = mesh_edges(mesh);
  std::size_t drawn = 0;
  auto plot = [&](long x, long y) {
    if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
    for (int c = 0; c < 3 && c < image.channels; ++c)
      image.at(static_cast<int>(x), static_cast<int>(y), c) = rgb[static_cast<std::size_t>(c)];
    ++drawn;
  };
  for (const auto& [a, b] : edges) {
    // In camera space, clipped to z ≥ near; then projected with the rasterizer's pixel centres.
    Eigen::Vector3d p = cam.R * mesh.V.row(a).transpose() + cam.t, q = cam.R * mesh.V.row(b).transpose() + cam.t;
    if (p.z() < kNear && q.z() < kNear) continue;
    if (p.z() < kNear) p = p + (q - p) * ((kNear - p.z()) / (q.z() - p.z()));
    if (q.z() < kNear) q = q + (p - q) * ((kNear - q.z()) / (p.z() - q.z()));
    const double u0 = cam.fx * p.x() / p.z() + cam.cx - 0.5, v0 = cam.fy * p.y() / p.z() + cam.cy - 0.5;
    const double u1 = cam.fx * q.x() / q.z() + cam.cx - 0.5, v1 = cam.fy * q.y() / q.z() + cam.cy - 0.5;
    // Clipped to the image (Liang–Barsky), so an edge passing close to the camera stays short.
    double t0 = 0, t1 = 1;
    const double du = u1 - u0, dv = v1 - v0;
    bool visible = true;
    auto clip = [&](double den, double num) {  // keeps t where num + t·den ≥ 0
      if (den == 0) {
        visible = visible && num >= 0;
      } else if (den > 0) {
        t0 = std::max(t0, -num / den);
      } else {
        t1 = std::min(t1, -num / den);
      }
    };
    clip(du, u0 + 1), clip(-du, image.width - u0), clip(dv, v0 + 1), clip(-dv, image.height - v0);
    if (!visible || t0 > t1) continue;
    const double x0 = u0 + t0 * du, y0 = v0 + t0 * dv, x1 = u0 + t1 * du, y1 = v0 + t1 * dv;
    const long steps = static_cast<long>(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))) + 1;
    for (long s = 0; s <= steps; ++s) {
      const double t = static_cast<double>(s) / static_cast<double>(steps);
      plot(std::lround(x0 + t * (x1 - x0)), std::lround(y0 + t * (y1 - y0)));
    }
  }
  return drawn;
}

nlohmann::json render_frames(const std::function<FrameRenderer(int)>& prepare, const std::vector<Camera>& cams,
                             const std::filesystem::path& dir, int first, int last, bool quiet) {
  std::filesystem::create_directories(dir / "frames");
  const std::vector<std::string> names = unique_frame_names(cams);
  nlohmann::json frames = nlohmann::json::array();
  Progress bar("frames", static_cast<std::size_t>(last - first) * cams.size(), quiet, "images");
  std::size_t done = 0;
  for (int k = first; k < last; ++k) {
    const FrameRenderer render = [&] {
      const Activity doing("preparing frame " + std::to_string(k));
      return prepare(k);
    }();
    nlohmann::json files = nlohmann::json::array();
    for (std::size_t v = 0; v < cams.size(); ++v) {
      const Activity doing("rendering frame " + std::to_string(k) + " of " + names[v]);
      const std::filesystem::path f = frame_path(dir, names[v], k);
      write_image(f, render(cams[v]));
      files.push_back(f.string());
      bar.update(++done);
    }
    frames.push_back({{"frame", k}, {"files", files}});
  }
  bar.finish();
  return frames;
}

}  // namespace sd::tools
