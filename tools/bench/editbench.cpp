// editbench: what nested-cage edits of a radiance field cost and how exact they are. Per edit
// file: unedited vs edited render time (--warp exact and grid), the grid's build time (as
// nerfedit builds it, near occupied space, and over the whole outer box), grid vs exact warp
// error at points of the edited field's occupied space, and a 200-vertex outer cage's grid build.
// With --splats and --cameras: the consistency of one edit applied to the splat scene and to a
// field trained on its renders, from held-out cameras.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/core/rng.h>
#include <sd/radiance/edit.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/edit/apply.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>

#include "support/cli.h"
#include "support/report.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

namespace {
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// A closed UV sphere (ellipsoid) with `rings` rings of `segments` vertices and two poles.
Mesh ellipsoid(const Eigen::Vector3d& c, const Eigen::Vector3d& r, int rings, int segments) {
  Mesh m;
  m.V.resize(2 + rings * segments, 3);
  m.V.row(0) = (c + Eigen::Vector3d(0, 0, -r.z())).transpose();
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double th = M_PI * (i + 1) / (rings + 1) - M_PI / 2, ph = 2 * M_PI * j / segments;
      m.V.row(1 + i * segments + j) = (c + Eigen::Vector3d(r.x() * std::cos(th) * std::cos(ph),
                                                           r.y() * std::cos(th) * std::sin(ph), r.z() * std::sin(th)))
                                          .transpose();
    }
  const int top = 1 + rings * segments;
  m.V.row(top) = (c + Eigen::Vector3d(0, 0, r.z())).transpose();
  std::vector<Eigen::RowVector3i> f;
  for (int j = 0; j < segments; ++j) f.emplace_back(0, 1 + (j + 1) % segments, 1 + j);
  for (int i = 0; i + 1 < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const int a = 1 + i * segments + j, b = 1 + i * segments + (j + 1) % segments, a2 = a + segments,
                b2 = b + segments;
      f.emplace_back(a, b, b2), f.emplace_back(a, b2, a2);
    }
  for (int j = 0; j < segments; ++j)
    f.emplace_back(top, 1 + (rings - 1) * segments + j, 1 + (rings - 1) * segments + (j + 1) % segments);
  m.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t k = 0; k < f.size(); ++k) m.F.row(static_cast<Eigen::Index>(k)) = f[k];
  return m;
}

double render_all(const NerfModel& m, const std::vector<Camera>& cams, const std::array<float, 3>& bg,
                  const FieldWarp* w, const OccupancyGrid* occ, std::vector<Image>* out,
                  std::size_t* samples = nullptr) {
  const auto t = Clock::now();
  if (samples) *samples = 0;
  for (const Camera& c : cams) {
    NerfModel::Render r = m.render(c, bg, 0, w, occ);
    if (samples) *samples += r.samples;
    if (out) out->push_back(std::move(r.rgb));
  }
  return since(t);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Benchmark nested-cage edits of a radiance field: render time edited vs unedited, warp grid build, grid vs exact "
      "error, "
      "and (with --splats/--cameras) splat/field consistency."};
  std::vector<std::string> edits{"scenes/edits/creature_tail_lift.json", "scenes/edits/creature_head_tilt.json",
                                 "scenes/edits/creature_head_move.json"};
  std::string scene, splats, cameras, dump, report_path;
  int resolution = 96, consistency_views = 10;
  bool consistency_only = false;
  app.add_option("edits", edits, "edit files (default: the two scenes/edits examples)");
  app.add_option("--scene", scene, "the .ngp field to edit (default: each file's scene)");
  app.add_option("--resolution", resolution, "warp grid resolution")->check(CLI::Range(2, 1024));
  app.add_option("--splats", splats, "the splat scene the field was trained on (consistency)");
  app.add_option("--cameras", cameras, "held-out cameras (transforms_test.json) for the consistency figure");
  app.add_option("--consistency-views", consistency_views, "how many of those cameras")->check(CLI::Range(1, 1000));
  app.add_flag("--consistency-only", consistency_only, "skip the grid builds and the error measurement");
  app.add_option("--report", report_path, "write the figures as JSON here");
  app.add_option("--dump", dump, "write the consistency views here (sheets: splats and field, before and after)");
  return tools::run_tool("editbench", argc, argv, app, [&]() -> int {
    nlohmann::json report = nlohmann::json::array();
    std::printf("editbench: %d³ warp grid, default tolerance; times in seconds for all views together\n", resolution);
    for (const std::string& file : edits) {
      // (An auto inner cage is built around the field's occupied cells, and the splats get the same maps.)
      std::optional<NerfModel> loaded;  // (loaded once, for the auto cages and the renders)
      const EditFile spec = read_edit_file(file, [&](const fs::path& s, const Region& region) {
        if (!loaded) loaded.emplace(NerfModel::load(scene.empty() ? s : fs::path(scene)));
        return field_content(*loaded, region);
      });
      const fs::path field = scene.empty() ? spec.scene : fs::path(scene);
      const NerfModel m = loaded ? std::move(*loaded) : NerfModel::load(field);
      const std::vector<Camera> cams = edit_cameras(spec, occupied_points(m));
      const auto& bg = spec.render.background;
      std::printf("\n%s (%s, %s; field %s; %zu views %dx%d)\n", file.c_str(),
                  spec.edits[0].options.mode == NestedMode::Continuous ? "continuous" : "discrete",
                  spec.edits[0].options.coords == Coords::Mvc ? "mvc" : "green", field.c_str(), cams.size(),
                  cams[0].width, cams[0].height);
      std::vector<Image> exact_images, grid_images;
      FieldWarp exact = edit_warp(spec);
      auto t = Clock::now();
      const OccupancyGrid occ = edited_occupancy(m, exact);
      const double occ_s = since(t);
      FieldWarp grid = edit_warp(spec);
      InverseGridOptions go;
      go.resolution = resolution;
      t = Clock::now();
      grid.use_grid(go, &m, &occ);
      const double build_s = since(t);
      nlohmann::json entry = {{"edit", file}, {"field", field.string()}};
      if (!consistency_only) {
        render_all(m, cams, bg, nullptr, nullptr, nullptr);  // warm up
        // (Unedited and grid renders: the best of three, alternated, against this machine's noise.)
        std::size_t plain_n = 0, grid_n = 0;
        double plain_s = 1e300, grid_s = 1e300;
        const double exact_s = render_all(m, cams, bg, &exact, &occ, &exact_images);
        for (int rep = 0; rep < 3; ++rep) {
          plain_s = std::min(plain_s, render_all(m, cams, bg, nullptr, nullptr, nullptr, &plain_n));
          grid_images.clear();
          grid_s = std::min(grid_s, render_all(m, cams, bg, &grid, &occ, &grid_images, &grid_n));
        }
        double psnr_sum = 0;
        for (std::size_t v = 0; v < cams.size(); ++v) psnr_sum += psnr(grid_images[v], exact_images[v]);
        const WarpStats ws = grid.stats(0);
        const double pulled = static_cast<double>(ws.pulled);
        std::printf(
            "  render: unedited %.3f, edited exact %.3f (%.1fx), edited grid %.3f (%.2fx); edited occupancy %.2f s; "
            "samples unedited %zu, edited %zu\n",
            plain_s, exact_s, exact_s / plain_s, grid_s, grid_s / plain_s, occ_s, plain_n, grid_n);
        std::printf(
            "  grid samples: %.1f %% interpolated, %.1f %% polished, %.1f %% solved next to the cages, %.1f %% exact; "
            "grid vs exact renders %.1f dB\n",
            100 * (ws.from_grid - ws.polished - ws.solved) / pulled, 100 * ws.polished / pulled,
            100 * ws.solved / pulled, 100 * ws.exact / pulled, psnr_sum / static_cast<double>(cams.size()));
        entry["render_seconds"] = {{"unedited", plain_s}, {"exact", exact_s}, {"grid", grid_s}};
        entry["grid_build_seconds"] = build_s;
        const NestedInverseGrid::Stats& gs = grid.grid(0)->stats();
        t = Clock::now();
        const NestedInverseGrid whole(grid.edits()[0], InverseGridOptions{resolution, go.tolerance, {}});
        const double whole_s = since(t);
        std::printf(
            "  grid build: near occupied space %.2f s (%zu nodes solved, %zu of %zu cells); whole outer box %.2f s "
            "(%zu nodes, %.2f evaluations of f each)\n",
            build_s, gs.nodes_solved, gs.cells_needed, gs.cells, whole_s, whole.stats().nodes_solved,
            double(whole.stats().evaluations) / double(std::max<std::size_t>(1, whole.stats().nodes_solved)));
        // Grid vs exact at random points of occupied cells inside the outer box.
        const NestedCageMap& e = grid.edits()[0];
        const NestedInverseGrid& g = *grid.grid(0);
        Rng rng(3);
        const int r = occ.resolution();
        Eigen::Vector3d blo, ext;
        for (int a = 0; a < 3; ++a)
          blo(a) = m.box_lo()[static_cast<std::size_t>(a)],
          ext(a) = double(m.box_hi()[static_cast<std::size_t>(a)]) - m.box_lo()[static_cast<std::size_t>(a)];
        double worst[3] = {0, 0, 0}, sum[3] = {0, 0, 0};
        std::size_t count[3] = {0, 0, 0}, tried = 0;
        while (count[0] + count[1] + count[2] < 100000 && tried < 50000000) {
          ++tried;
          const int i = static_cast<int>(rng.uniform(0, r)), j = static_cast<int>(rng.uniform(0, r)),
                    k = static_cast<int>(rng.uniform(0, r));
          if (!occ.occupied_cell(std::min(i, r - 1), std::min(j, r - 1), std::min(k, r - 1))) continue;
          const Eigen::Vector3d y = blo + (Eigen::Vector3d(i, j, k) +
                                           Eigen::Vector3d(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 1)))
                                                  .cwiseProduct(ext) /
                                              r;
          const NestedInverseGrid::Lookup l = g.lookup(y);
          const int kind = l.answer == NestedInverseGrid::Answer::Moved      ? 0
                           : l.answer == NestedInverseGrid::Answer::Polished ? 1
                           : l.answer == NestedInverseGrid::Answer::Solved   ? 2
                                                                             : -1;
          if (kind < 0) continue;
          const NestedCageMap::Inverse x = e.inverse(y);
          if (!x.converged) continue;
          const double err = (l.x - x.x).norm() / e.scale();
          worst[kind] = std::max(worst[kind], err), sum[kind] += err, ++count[kind];
        }
        std::printf(
            "  grid vs exact g(y), × outer-box diagonal (%.3g): interpolated mean %.2e max %.2e (%zu points), polished "
            "mean %.2e max %.2e (%zu), solved next to the cages mean %.2e max %.2e (%zu)\n",
            e.scale(), count[0] ? sum[0] / count[0] : 0.0, worst[0], count[0], count[1] ? sum[1] / count[1] : 0.0,
            worst[1], count[1], count[2] ? sum[2] / count[2] : 0.0, worst[2], count[2]);
        const char* kinds[3] = {"interpolated", "polished", "solved_near_cages"};
        for (int kind = 0; kind < 3; ++kind)
          entry["grid_vs_exact"][kinds[kind]] = {
              {"points", count[kind]}, {"mean", count[kind] ? sum[kind] / count[kind] : 0.0}, {"max", worst[kind]}};
        entry["samples_percent"] = {{"interpolated", 100 * (ws.from_grid - ws.polished - ws.solved) / pulled},
                                    {"polished", 100 * ws.polished / pulled},
                                    {"solved_near_cages", 100 * ws.solved / pulled},
                                    {"exact", 100 * ws.exact / pulled}};
        entry["grid_build_whole_box_seconds"] = whole_s;
        // The same edit with a 200-vertex outer cage (an ellipsoid inside the outer box).
        const EditEntry& first = spec.edits[0];
        const Eigen::Vector3d olo = first.outer.V.colwise().minCoeff().transpose(),
                              ohi = first.outer.V.colwise().maxCoeff().transpose();
        const Mesh round = ellipsoid(0.5 * (olo + ohi), 0.5 * (ohi - olo) * 0.98, 18, 11);
        try {
          const NestedCageMap big(first.inner, first.target, round, first.options);
          t = Clock::now();
          const NestedInverseGrid bg_whole(big, InverseGridOptions{resolution, go.tolerance, {}});
          const double round_s = since(t);
          std::printf(
              "  %lld-vertex outer cage: grid build over the whole outer box %.2f s (%zu nodes solved, %zu "
              "unconverged, %.2f evaluations of f each)\n",
              static_cast<long long>(round.V.rows()), round_s, bg_whole.stats().nodes_solved,
              bg_whole.stats().nodes_unconverged,
              double(bg_whole.stats().evaluations) / double(std::max<std::size_t>(1, bg_whole.stats().nodes_solved)));
          entry["outer_200_vertices"] = {{"vertices", round.V.rows()}, {"grid_build_whole_box_seconds", round_s}};
        } catch (const InvalidInput& x) {
          std::printf("  200-vertex outer cage: skipped (%s)\n", x.what());
        }
      }
      // Consistency: the same edit on the splats and on the field, from held-out cameras.
      if (!splats.empty() && !cameras.empty()) {
        std::vector<Camera> test_cams = read_camera_file(cameras);
        if (test_cams.size() > static_cast<std::size_t>(consistency_views))
          test_cams.resize(static_cast<std::size_t>(consistency_views));
        const Gaussians before = read_gaussians(splats);
        Gaussians after = before;
        edit_gaussians(after, edit_maps(spec));
        Rasterizer rast;
        RenderResult out;
        RasterOptions ro;
        ro.background = bg;
        double p_before = 0, p_after = 0;
        int view = 0;
        for (const Camera& c : test_cams) {
          rast.render(before, c, ro, out);
          const Image sb = out.rgb_image();
          rast.render(after, c, ro, out);
          const Image sa = out.rgb_image();
          const Image fb = m.render(c, bg).rgb, fa = m.render(c, bg, 0, &grid, &occ).rgb;
          p_before += psnr(fb, sb);
          p_after += psnr(fa, sa);
          if (!dump.empty()) {
            fs::create_directories(dump);
            auto diff = [](const Image& a, const Image& b) {
              Image d = a;
              for (std::size_t p = 0; p < d.data.size(); ++p)
                d.data[p] = std::min(1.0f, 4 * std::abs(a.data[p] - b.data[p]));
              return d;
            };
            auto big = [](const Image& a) {  // 3× larger, nearest: the test views are small
              Image b(3 * a.width, 3 * a.height, a.channels);
              for (int y = 0; y < b.height; ++y)
                for (int x = 0; x < b.width; ++x)
                  for (int k = 0; k < a.channels; ++k) b.at(x, y, k) = a.at(x / 3, y / 3, k);
              return b;
            };
            write_image(fs::path(dump) / (fs::path(file).stem().string() + "_" + std::to_string(view) + ".png"),
                        side_by_side({big(sa), big(fa), big(diff(sb, fb)), big(diff(sa, fa))},
                                     {"splats edited", "field edited", "4x difference before", "4x difference after"}));
          }
          ++view;
        }
        const double n = static_cast<double>(test_cams.size());
        std::printf(
            "  consistency (%zu held-out views): PSNR(field, splats) unedited %.2f dB, edited %.2f dB (drop %.2f dB; "
            "target <= 1.5)\n",
            test_cams.size(), p_before / n, p_after / n, (p_before - p_after) / n);
        entry["consistency"] = {{"views", test_cams.size()},
                                {"unedited_db", p_before / n},
                                {"edited_db", p_after / n},
                                {"drop_db", (p_before - p_after) / n}};
      }
      report.push_back(entry);
    }
    if (!report_path.empty()) tools::write_report(report_path, {{"edits", report}});
    return 0;
  });
}
