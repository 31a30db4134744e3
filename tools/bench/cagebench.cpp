// cagebench: cage building figures for `make bench`. For each mesh and vertex count: time, ms per
// initial edge, Metro-like distances to the input and the exact guarantees — for the enveloping
// method and for a baseline (plain QEM simplification of an outer offset surface).
#include <sd/core/cage/build.h>
#include <sd/core/cage/proxy.h>
#include <sd/core/error.h>
#include <sd/core/mesh/io.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>
#include <sd/splat/synthetic.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  CLI::App app{"Benchmark automatic cage building against an offset-and-decimate baseline."};
  std::string dir = "../shared/data/meshes", report_path;
  std::vector<std::string> meshes = {"bunny.off",     "spot.obj", "fertility.off", "fandisk.obj",
                                     "armadillo.obj", "cow.obj",  "truck.obj"};
  std::vector<int> counts = {50, 100, 150, 200, 300};
  double baseline_offset = 0.02;
  app.add_option("--dir", dir, "folder with the meshes");
  app.add_option("--meshes", meshes, "mesh files in --dir");
  app.add_option("--vertices", counts, "cage vertex counts");
  app.add_option("--baseline-offset", baseline_offset, "offset of the baseline's surface, relative to the diagonal");
  app.add_option("--report", report_path, "write a JSON report here");
  std::vector<std::string> splats = {"../shared/data/splats/bulba.ply", "flat:1", "flat:2"};
  std::vector<int> splat_counts = {50, 100, 150, 200, 300};
  app.add_option("--splats", splats,
                 "3DGS scenes (.ply), or flat:SEED for a generated flat capture (makescene --flat-capture)");
  app.add_option("--splat-vertices", splat_counts, "cage vertex counts for the 3DGS scenes");
  return tools::run_tool("cagebench", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    for (const auto& name : meshes) paths.read("mesh", fs::path(dir) / name);
    for (const auto& name : splats)
      if (name.rfind("flat:", 0) != 0) paths.read("3DGS scene", name);
    paths.write("--report", report_path);
    paths.check();
    nlohmann::json rows = nlohmann::json::array();
    std::printf("%-16s %5s | %-6s %8s %8s %6s %9s %9s %9s %-6s | %9s %9s %-6s\n", "mesh", "N", "path", "total s",
                "ms/edge", "V", "hausdorff", "mean", "rms", "ok", "base haus", "base mean", "ok");
    for (const auto& name : meshes) {
      const fs::path path = fs::path(dir) / name;
      if (!fs::exists(path)) {
        std::printf("%-16s skipped (not found)\n", name.c_str());
        continue;
      }
      const Mesh m = read_mesh(path);
      ProxyOptions po;
      po.offset = baseline_offset;
      const Mesh offset = offset_proxy(m, po).surface;
      for (int n : counts) {
        BuildCageOptions o;
        o.simplify.target_vertices = n;
        o.proxy = ProxyMode::Auto;  // direct on clean meshes; an offset proxy for messy ones (cow, truck)
        o.verify = true;
        o.measure = true;
        o.name = name;
        const BuiltCage built = build_cage(m, o);
        const CageStats& st = built.simplify;
        const double simplify_secs = st.seconds;
        // Edges of the surface that was simplified (the input, or its proxy).
        const std::size_t edges = (built.proxy ? built.proxy->faces : static_cast<std::size_t>(m.F.rows())) * 3 / 2;
        const char* path_used = built.proxy ? "proxy" : "direct";
        // Building time: collapse, push-out and tightening (not the measurements).
        const double secs = built.seconds - built.verify_seconds - built.distance_seconds;
        const SurfaceDistances& d = *built.distances;
        const CageVerification& v = *built.verification;
        CageOptions b = o.simplify;
        b.enveloping = false;
        const Mesh base = simplify_envelope(offset, b).cage;
        const SurfaceDistances db = surface_distances(m, base, 100000);
        const CageVerification vb = verify_cage(base, m);
        std::printf("%-16s %5d | %-6s %8.2f %8.4f %6ld %8.3f%% %8.3f%% %8.3f%% %-6s | %8.3f%% %8.3f%% %-6s\n",
                    name.c_str(), n, path_used, secs, 1e3 * simplify_secs / edges,
                    static_cast<long>(built.cage.V.rows()), 100 * d.hausdorff() / d.diagonal,
                    100 * d.mean() / d.diagonal, 100 * d.rms() / d.diagonal, v.ok() ? "yes" : "NO",
                    100 * db.hausdorff() / db.diagonal, 100 * db.mean() / db.diagonal, vb.ok() ? "yes" : "no");
        std::fflush(stdout);
        rows.push_back({{"mesh", name},
                        {"vertices", n},
                        {"cage_vertices", built.cage.V.rows()},
                        {"path", path_used},
                        {"stop_reason", st.stop_reason},
                        {"seconds", secs},
                        {"simplify_seconds", simplify_secs},
                        {"ms_per_edge", 1e3 * simplify_secs / edges},
                        {"hausdorff", d.hausdorff() / d.diagonal},
                        {"mean", d.mean() / d.diagonal},
                        {"rms", d.rms() / d.diagonal},
                        {"guarantees", v.verdict()},
                        {"baseline",
                         {{"hausdorff", db.hausdorff() / db.diagonal},
                          {"mean", db.mean() / db.diagonal},
                          {"rms", db.rms() / db.diagonal},
                          {"guarantees", vb.verdict()}}}});
      }
    }
    // 3DGS scenes: build_splat_cage (proxy, closing, collapse, tightening), Hausdorff to the grown
    // union *without* the closing (what the user's content is), guarantees, what is left outside.
    std::printf("\n%-16s %5s | %8s %6s %9s %9s %-4s | %8s %8s | %s\n", "scene", "N", "total s", "V", "hausdorff",
                "mean", "ok", "outside", "opacity", "haus <= 1.5x haus(2N)");
    for (const auto& name : splats) {
      Gaussians g;
      if (name.rfind("flat:", 0) == 0) {
        FlatCaptureOptions fo;
        fo.seed = std::stoull(name.substr(5));
        g = flat_capture(fo);
      } else if (fs::exists(name)) {
        g = read_gaussians(name);
      } else {
        std::printf("%-16s skipped (not found)\n", name.c_str());
        continue;
      }
      SplatProxyOptions open;
      open.closing = 0;
      const Mesh grown = splat_proxy(g, open).surface;
      std::vector<double> haus;
      std::vector<nlohmann::json> scene_rows;
      for (int n : splat_counts) {
        SplatCageOptions so;
        so.cage.simplify.target_vertices = n;
        so.cage.verify = true;
        so.cage.name = name;
        const SplatCage c = build_splat_cage(g, so);
        const double secs = c.seconds - c.verify_seconds;
        const SurfaceDistances d = surface_distances(grown, c.cage, 100000);
        haus.push_back(d.hausdorff() / d.diagonal);
        scene_rows.push_back({{"scene", name},
                              {"vertices", n},
                              {"cage_vertices", c.cage.V.rows()},
                              {"seconds", secs},
                              {"hausdorff", d.hausdorff() / d.diagonal},
                              {"mean", d.mean() / d.diagonal},
                              {"guarantees", c.ok() ? "all guarantees hold" : c.verification->verdict()},
                              {"gaussians_outside", c.gaussians_outside},
                              {"opacity_outside", c.opacity_outside},
                              {"closing", c.splat_proxy.closing},
                              {"stop_reason", c.simplify.stop_reason}});
        std::printf("%-16s %5d | %8.2f %6ld %8.2f%% %8.2f%% %-4s | %8zu %7.2f%% |", fs::path(name).filename().c_str(),
                    n, secs, static_cast<long>(c.cage.V.rows()), 100 * d.hausdorff() / d.diagonal,
                    100 * d.mean() / d.diagonal, c.ok() ? "yes" : "NO", c.gaussians_outside, 100 * c.opacity_outside);
        // The rule against exploding coarse cages: Hausdorff at N at most 1.5x that at 2N.
        const auto it = std::find(splat_counts.begin(), splat_counts.end(), n / 2);
        if (n % 2 == 0 && it != splat_counts.end()) {
          const double h_half = haus[static_cast<std::size_t>(it - splat_counts.begin())];
          std::printf(" N=%d: %.2fx %s", n / 2, h_half / haus.back(), h_half <= 1.5 * haus.back() ? "yes" : "NO");
        }
        std::printf("\n");
        std::fflush(stdout);
      }
      for (auto& r : scene_rows) rows.push_back(r);
    }
    std::printf(
        "\n3DGS rows: total = proxy + collapse + tightening; Hausdorff and mean to the grown union without the\n"
        "closing, relative to its diagonal; outside = Gaussians left outside the cage (floaters, fringe, faint),\n"
        "opacity = their share of the opacity mass\n");
    std::printf(
        "meshes: path = direct, or an offset proxy for messy input (with its closing); total = check, proxy,\n"
        "simplification, push-out, tightening; ms/edge: the simplification step (with push-out) per initial\n"
        "edge of the surface simplified, single thread; V: vertices reached; distances relative to the input's\n"
        "bounding-box diagonal;\n");
    std::printf("baseline = plain QEM of the %.0f%% offset surface\n", 100 * baseline_offset);
    if (!report_path.empty()) tools::write_report(report_path, rows);
    return 0;
  });
}
