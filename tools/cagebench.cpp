// cagebench: cage building figures for `make bench`. For each mesh and vertex count: time, ms per
// initial edge, Metro-like distances to the input and the exact guarantees — for the enveloping
// method and for a baseline (plain QEM simplification of an outer offset surface).
#include <sd/core/cage/build.h>
#include <sd/core/cage/proxy.h>
#include <sd/core/error.h>
#include <sd/core/mesh/io.h>

#include "cli.h"

#include <chrono>
#include <cstdio>

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  CLI::App app{"Benchmark automatic cage building against an offset-and-decimate baseline."};
  std::string dir = "../shared/data/meshes", report_path;
  std::vector<std::string> meshes = {"bunny.off", "spot.obj", "fertility.off", "fandisk.obj", "armadillo.obj"};
  std::vector<int> counts = {100, 200, 300, 500};
  double baseline_offset = 0.02;
  app.add_option("--dir", dir, "folder with the meshes");
  app.add_option("--meshes", meshes, "mesh files in --dir");
  app.add_option("--vertices", counts, "cage vertex counts");
  app.add_option("--baseline-offset", baseline_offset, "offset of the baseline's surface, relative to the diagonal");
  app.add_option("--report", report_path, "write a JSON report here");
  return tools::run_tool("cagebench", argc, argv, app, [&]() -> int {
    nlohmann::json rows = nlohmann::json::array();
    std::printf("%-16s %5s | %8s %8s %9s %9s %9s %-6s | %9s %9s %-6s\n", "mesh", "N", "total s", "ms/edge", "hausdorff",
                "mean", "rms", "ok", "base haus", "base mean", "ok");
    for (const auto& name : meshes) {
      const fs::path path = fs::path(dir) / name;
      if (!fs::exists(path)) {
        std::printf("%-16s skipped (not found)\n", name.c_str());
        continue;
      }
      const Mesh m = read_mesh(path);
      const std::size_t edges = static_cast<std::size_t>(m.F.rows()) * 3 / 2;
      ProxyOptions po;
      po.offset = baseline_offset;
      const Mesh offset = offset_proxy(m, po).surface;
      for (int n : counts) {
        BuildCageOptions o;
        o.simplify.target_vertices = n;
        o.proxy = ProxyMode::Off;  // the direct method on clean meshes (no fallback to a proxy)
        o.verify = true;
        o.measure = true;
        o.name = name;
        const BuiltCage built = build_cage(m, o);
        const CageStats& st = built.simplify;
        const double simplify_secs = st.seconds;
        // Building time: collapse, push-out and tightening (not the measurements).
        const double secs = built.seconds - built.verify_seconds - built.distance_seconds;
        const SurfaceDistances& d = *built.distances;
        const CageVerification& v = *built.verification;
        CageOptions b = o.simplify;
        b.enveloping = false;
        const Mesh base = simplify_envelope(offset, b).cage;
        const SurfaceDistances db = surface_distances(m, base, 100000);
        const CageVerification vb = verify_cage(base, m);
        std::printf("%-16s %5d | %8.2f %8.4f %8.3f%% %8.3f%% %8.3f%% %-6s | %8.3f%% %8.3f%% %-6s\n", name.c_str(), n, secs,
                    1e3 * simplify_secs / edges, 100 * d.hausdorff() / d.diagonal, 100 * d.mean() / d.diagonal,
                    100 * d.rms() / d.diagonal, v.ok() ? "yes" : "NO", 100 * db.hausdorff() / db.diagonal,
                    100 * db.mean() / db.diagonal, vb.ok() ? "yes" : "no");
        std::fflush(stdout);
        rows.push_back({{"mesh", name}, {"vertices", n}, {"seconds", secs}, {"simplify_seconds", simplify_secs}, {"ms_per_edge", 1e3 * simplify_secs / edges},
                        {"hausdorff", d.hausdorff() / d.diagonal}, {"mean", d.mean() / d.diagonal},
                        {"rms", d.rms() / d.diagonal}, {"guarantees", v.verdict()},
                        {"baseline", {{"hausdorff", db.hausdorff() / db.diagonal}, {"mean", db.mean() / db.diagonal},
                                      {"rms", db.rms() / db.diagonal}, {"guarantees", vb.verdict()}}}});
      }
    }
    std::printf("total: simplification + push-out + tightening; ms/edge: the simplification step (with push-out) per\n"
                "initial edge, single thread; distances relative to the input's bounding-box diagonal;\n");
    std::printf("baseline = plain QEM of the %.0f%% offset surface\n",
                100 * baseline_offset);
    if (!report_path.empty()) tools::write_report(report_path, rows);
    return 0;
  });
}
