// cagebuild: automatic enveloping cage of a mesh, a 3DGS scene, a polygon or a mask (the seed paper, [seed-cage]).
#include <sd/core/cage/build.h>
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/io.h>
#include <sd/core/polygon/cage2d.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>

#include <chrono>
#include <cstdio>
#include <memory>

#include "support/cli.h"
#include "support/paths.h"
#include "support/progress.h"
#include "support/report.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

struct Args2d {
  std::string input, output, report, overlay;
  int vertices;
  double tolerance;
  bool no_sc, no_sn, no_push, verify, quiet, no_csir;
};

int run_2d(const Args2d& a, PlanarInput kind) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string oext = lower_extension(a.output);
  if (oext != ".obj" && oext != ".txt" && oext != ".xy")
    throw InvalidInput(a.output + ": a 2D cage is written as .obj (v/l) or .txt (x y lines)");
  if (!a.overlay.empty() && lower_extension(a.overlay) != ".svg")
    throw InvalidInput(a.overlay + ": the overlay is written as .svg");
  MaskOutlineStats mask;
  Polygon2 model;
  if (kind == PlanarInput::Mask) {
    MaskOutline m = polygon_from_mask(a.input);
    model = std::move(m.outline);
    mask = m.stats;
  } else {
    model = read_polygon(a.input);
  }
  if (!is_simple_polygon(model))
    throw InvalidInput(a.input + ": the polygon crosses itself (a simple polygon is needed)");
  if (a.vertices > model.size())
    throw InvalidInput(a.input + ": " + std::to_string(a.vertices) + " vertices requested but the polygon has only " +
                       std::to_string(model.size()));
  Cage2dOptions o;
  o.target_vertices = a.vertices;
  o.tolerance = a.tolerance;
  o.use_sc = !a.no_sc;
  o.use_sn = !a.no_sn;
  o.push_out = !a.no_push;
  o.csir = !a.no_csir;
  const PolygonCage built = build_polygon_cage(model, o);
  const Polygon2& cage = built.cage;
  const Cage2dStats& st = built.stats;
  const auto tv = std::chrono::steady_clock::now();
  const PolygonCageCheck v = verify_polygon_cage(cage, model);
  const double verify_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
  write_polygon(a.output, cage);
  if (!a.overlay.empty()) {
    write_svg(a.overlay, {{&model, "none", "#8fb8de", 1.0, false}, {&cage, "#1b2a49", "none", 2.0, true}});
  }
  int code = 0;
  nlohmann::json rj = st;
  rj["input"] = a.input;
  rj["dimension"] = 2;
  rj["cage_vertices"] = cage.size();
  rj["options"] = {{"sc", o.use_sc}, {"sn", o.use_sn}, {"csir", o.csir}};
  if (kind == PlanarInput::Mask)
    rj["mask"] = {
        {"width", mask.width}, {"height", mask.height}, {"outlines", mask.loops}, {"dark_foreground", mask.inverted}};
  const PolygonDistances d = polygon_distances(model, cage);
  rj["distances"] = d;
  rj["distances"]["area_ratio"] = signed_area(cage) / signed_area(model);
  rj["verification"] = v;
  rj["verification"]["seconds"] = verify_seconds;
  if (a.verify && !v.ok()) {
    std::fprintf(stderr, "cagebuild: verification failed: %s (cage written anyway for inspection)\n",
                 v.verdict().c_str());
    code = 3;
  }
  rj["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!a.report.empty()) tools::write_report(a.report, rj);
  if (!a.quiet) {
    std::fprintf(stderr, "cagebuild: polygon %zu -> %zu vertices (%s", st.input_vertices,
                 static_cast<std::size_t>(cage.size()), st.stop_reason.c_str());
    if (st.csir_lenses || st.csir_kinks)
      std::fprintf(stderr, "; CSIR removed %zu overlaps and %zu loops, %+ld vertices", st.csir_lenses, st.csir_kinks,
                   st.csir_added_vertices);
    if (st.fell_back)
      std::fprintf(stderr, "; CSIR gave up (%s), rebuilt refusing overlaps", st.fallback_reason.c_str());
    std::fprintf(stderr, ") in %.2f s -> %s\n", st.seconds, a.output.c_str());
  }
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Build an enveloping cage (the seed paper [seed-cage]: constrained QEM edge collapse + CSIR) of a mesh, a 3DGS "
      "scene, a polygon or a mask outline."};
  std::string input, output, report_path, placement = "qem";
  int vertices = 300;
  double tolerance = std::numeric_limits<double>::infinity();
  bool no_sc = false, no_sn = false, verify = false, quiet = false, no_push = false, no_tighten = false;
  std::string proxy = "auto", region, proxy_out;
  double proxy_offset = ProxyOptions{}.offset, proxy_step = ProxyOptions{}.step, proxy_closing = -1;
  long proxy_budget = -1;
  double reach_tail = CageOptions{}.reach_tail;
  SplatProxyOptions spo;
  spo.core = true;  // the verification needs it
  std::string overlay;
  bool no_csir = false;
  app.add_option(
         "input", input,
         "closed mesh (.obj .off .ply .stl), 3DGS scene (.ply), polygon (.obj with v/l, .txt x y) or mask image")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--vertices", vertices, "cage vertex count")->check(CLI::Range(3, 10000000));
  app.add_option("--tolerance", tolerance,
                 "stop when the QEM error exceeds this (relative to the squared bbox diagonal)");
  app.add_flag("--no-sc", no_sc, "do not weight errors by the curvature term S_c");
  app.add_flag("--no-sn", no_sn, "do not weight errors by the normal term S_n");
  app.add_option("--placement", placement,
                 "replacing vertex objective: qem (QEM error) or volume (the paper's sum of D(v,f))")
      ->check(CLI::IsMember({"qem", "volume"}));
  app.add_flag("--no-push-out", no_push, "keep faces that touch the input where they are");
  app.add_option("--reach-tail", reach_tail,
                 "3D: from this many times the vertex count on, collapse where the new faces stay nearest the input "
                 "(reach) instead of the paper's S_c*S_n*QEM order (default: 2 for clean meshes, 0 through a proxy "
                 "and for 3DGS scenes; 0: the paper's order throughout)")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_flag("--no-tighten", no_tighten,
               "3D: skip the tightening pass (vertices moved toward the input where every guarantee still holds)");
  app.add_option("--proxy", proxy,
                 "simplify an outer offset surface of the input instead of the input itself: "
                 "auto (when the input is not a closed, manifold, outward mesh), on, off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_option("--region", region,
                 "partial cage around a region only: sphere:cx,cy,cz,r | box:x0,y0,z0,x1,y1,z1 | "
                 "plane:nx,ny,nz,d | indices:3,8,12 | indices:FILE (index list or JSON); implies --proxy on");
  app.add_option("--proxy-offset", proxy_offset,
                 "proxy offset, relative to the bounding-box diagonal (the finest: --proxy-budget can make it larger)")
      ->check(CLI::Range(1e-4, 0.5));
  app.add_option("--proxy-budget", proxy_budget,
                 "mesh proxy: at most about this many vertices, the offset grown to fit (default: 40 x vertices, "
                 "at least 10000; 0: none)")
      ->check(CLI::Range(0L, 1000000000L));
  tools::add_splat_proxy_options(app, spo, "3DGS input");
  app.add_option("--overlay", overlay, "2D input: also draw model and cage into this .svg");
  app.add_flag("--no-csir", no_csir,
               "2D input: refuse self-overlaps at collapse time instead of removing them afterwards (CSIR)");
  app.add_option("--proxy-step", proxy_step, "proxy grid step, relative to the proxy offset (smaller: finer, slower)")
      ->check(CLI::Range(0.2, 2.0));
  app.add_option("--proxy-closing", proxy_closing,
                 "mesh proxy: fill gaps and tunnels narrower than about twice this (relative to the diagonal; "
                 "default: 0.3/sqrt(vertices); 0: none)")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--proxy-out", proxy_out, "also write the surface that was simplified (proxy) here");
  app.add_option("-o,--out", output, "output cage (.obj .off .ply .stl)")->required();
  app.add_flag("--verify", verify, "check every guarantee with exact predicates; exit 3 when one fails");
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("cagebuild", argc, argv, app, [&]() -> int {
    const auto t0 = std::chrono::steady_clock::now();
    tools::PathPlan paths;
    paths.read("input", input);
    if (std::error_code ec; region.rfind("indices:", 0) == 0 && std::filesystem::exists(region.substr(8), ec))
      paths.read("--region file", region.substr(8));
    paths.write("-o", output);
    paths.write("--report", report_path);
    paths.write("--proxy-out", proxy_out);
    paths.write("--overlay", overlay);
    paths.check();
    if (const PlanarInput kind = planar_input_kind(input); kind != PlanarInput::None) {
      if (!region.empty()) throw InvalidInput(input + ": --region is for 3D meshes");
      return run_2d(
          {input, output, report_path, overlay, vertices, tolerance, no_sc, no_sn, no_push, verify, quiet, no_csir},
          kind);
    }
    if (vertices < 4) throw InvalidInput(input + ": a 3D cage needs at least 4 vertices");
    std::unique_ptr<tools::Progress> bar;
    BuildCageOptions bo;
    bo.simplify.target_vertices = vertices;
    bo.simplify.tolerance = tolerance;
    bo.simplify.use_sc = !no_sc;
    bo.simplify.use_sn = !no_sn;
    bo.simplify.placement = placement == "volume" ? Placement::Volume : Placement::Qem;
    bo.simplify.reach_tail = reach_tail;
    bo.simplify.progress = [&](std::size_t done, std::size_t total) {
      if (!bar) bar = std::make_unique<tools::Progress>("collapse", total, quiet, "edges");
      bar->update(done);
    };
    bo.proxy = proxy == "on" ? ProxyMode::On : proxy == "off" ? ProxyMode::Off : ProxyMode::Auto;
    bo.proxy_options.offset = proxy_offset;
    bo.proxy_options.step = proxy_step;
    bo.proxy_options.closing = proxy_closing;
    bo.proxy_options.max_vertices = proxy_budget;
    bo.push_out = !no_push;
    bo.tighten = !no_tighten;
    bo.verify = verify;
    bo.measure = true;
    bo.keep_proxy = !proxy_out.empty();
    bo.name = input;
    bo.notify = [&](const std::string& message) {
      if (bar) bar->finish();
      bar.reset();
      if (!quiet) std::fprintf(stderr, "cagebuild: %s\n", message.c_str());
    };
    nlohmann::json rj;
    BuiltCage built;
    std::size_t input_faces = 0;
    if (lower_extension(input) == ".ply" && is_gaussian_ply(input)) {
      // A 3DGS scene: the union of the kσ ellipsoids is the closed surface the cage envelops.
      if (!region.empty()) throw InvalidInput(input + ": --region is not supported for 3DGS scenes");
      const Gaussians g = tools::doing("reading " + input, [&] { return read_gaussians(input); });
      if (!quiet)
        std::fprintf(stderr, "cagebuild: %lld Gaussians; building the union of %.3g-sigma ellipsoids\n",
                     static_cast<long long>(g.size()), spo.k);
      SplatCageOptions so;
      so.cage = bo;
      so.proxy = spo;
      so.keep_proxy = !proxy_out.empty();
      // The enclosure of the centres is part of the verification.
      SplatCage c = build_splat_cage(g, so);
      if (!proxy_out.empty()) write_mesh(proxy_out, c.splat_proxy_surface);
      input_faces = c.splat_proxy.surface_faces;
      rj = tools::built_cage_json(c);
      rj["splat_proxy"] = tools::splat_proxy_json(c.splat_proxy, spo, c.centres_enclosed, c.splat_proxy_seconds);
      // Distances are to the proxy (the grown union without floaters; the ungrown union still
      // holds the floaters, which the cage leaves out on purpose).
      rj["distances"]["to"] = "splat proxy (grown ellipsoid union)";
      rj["gaussians_outside"] = c.gaussians_outside;
      rj["opacity_outside"] = c.opacity_outside;
      if (!quiet && c.gaussians_outside > 0)
        std::fprintf(
            stderr,
            "cagebuild: %zu Gaussians (%.2f %% of the opacity mass) left outside the cage: floaters, fringe and "
            "faint ones (splatdeform --outside keep leaves them as they are)\n",
            c.gaussians_outside, 100 * c.opacity_outside);
      built = std::move(c);
    } else {
      Mesh mesh = tools::doing("reading " + input, [&] { return read_mesh(input); });
      if (!region.empty()) {
        // Partial cage ([seed-cage] Fig. 12): cage the selected faces only; the patch is open, so it goes
        // through the proxy, and the guarantees are checked against the patch.
        if (mesh.F.rows() == 0) throw InvalidInput(input + ": no faces");
        mesh = region_submesh(mesh, select_region(mesh, parse_region(region)));
        bo.proxy = ProxyMode::On;
      }
      built = tools::doing("building the cage of " + input, [&] { return build_cage(mesh, bo); });
      if (!proxy_out.empty() && built.proxy) write_mesh(proxy_out, built.proxy_surface);
      input_faces = static_cast<std::size_t>(mesh.F.rows());
      rj = tools::built_cage_json(built);
      rj["splat_proxy"] = nullptr;
      rj["distances"]["to"] = "input";
    }
    if (bar) bar->finish();
    const Mesh& cage = built.cage;
    const CageStats& st = built.simplify;
    rj["input"] = input;
    rj["region"] = region.empty() ? nlohmann::json(nullptr) : nlohmann::json(region);
    rj["input_faces"] = input_faces;
    rj["options"] = {{"sc", !no_sc}, {"sn", !no_sn}, {"placement", placement}};
    int code = 0;
    if (verify && !built.ok()) {
      const std::string why = !built.verification->ok()
                                  ? built.verification->verdict()
                                  : std::to_string(built.points_outside) + " Gaussian centres outside the cage";
      std::fprintf(stderr, "cagebuild: verification failed: %s (cage written anyway for inspection)\n", why.c_str());
      code = 3;
    }
    write_mesh(output, cage);
    rj["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!report_path.empty()) tools::write_report(report_path, rj);
    if (!quiet)
      std::fprintf(stderr, "cagebuild: %zu -> %zu vertices (%s) in %.2f s -> %s\n", st.input_vertices,
                   st.output_vertices, st.stop_reason.c_str(), st.seconds, output.c_str());
    return code;
  });
}
