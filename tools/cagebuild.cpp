// cagebuild: automatic enveloping cage of a mesh, a 3DGS scene, a polygon or a mask (seed paper 000).
#include <sd/core/cage/proxy.h>
#include <sd/core/cage/push_out.h>
#include <sd/core/cage/region.h>
#include <sd/core/cage/simplify.h>
#include <sd/core/cage/tighten.h>
#include <sd/core/cage/verify.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/polygon/cage.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_proxy.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>

#include "cli.h"
#include "progress.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

// 2D input: a polygon file, or an OBJ with 'l' and no 'f' elements, or a mask image.
enum class Input2d { None, Polygon, Mask };
Input2d input_kind_2d(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" || ext == ".bmp" || ext == ".exr")
    return Input2d::Mask;
  if (ext == ".txt" || ext == ".xy" || ext == ".csv" || ext == ".dat") return Input2d::Polygon;
  if (ext == ".obj") {
    const std::string text = read_text_file(path);
    bool lines = false, faces = false;
    std::size_t at = 0;
    while (at < text.size()) {
      std::size_t end = text.find('\n', at);
      if (end == std::string::npos) end = text.size();
      std::size_t b = text.find_first_not_of(" \t", at);
      if (b < end && b + 1 < end && (text[b + 1] == ' ' || text[b + 1] == '\t')) {
        lines |= text[b] == 'l';
        faces |= text[b] == 'f';
      }
      at = end + 1;
    }
    if (lines && !faces) return Input2d::Polygon;
  }
  return Input2d::None;
}

// The report's distance block, for SurfaceDistances and PolygonDistances alike (one-sided maxima
// input→cage and cage→input, symmetric figures, the same relative to the input's diagonal).
template <class D>
nlohmann::json distances_json(const D& d) {
  return {{"hausdorff", d.hausdorff()},
          {"mean", d.mean()},
          {"rms", d.rms()},
          {"input_to_cage_max", d.max_ab},
          {"cage_to_input_max", d.max_ba},
          {"diagonal", d.diagonal},
          {"hausdorff_relative", d.hausdorff() / d.diagonal},
          {"mean_relative", d.mean() / d.diagonal},
          {"rms_relative", d.rms() / d.diagonal}};
}

struct Args2d {
  std::string input, output, report, overlay;
  int vertices;
  double tolerance;
  bool no_sc, no_sn, no_push, verify, quiet, no_csir;
};

int run_2d(const Args2d& a, Input2d kind) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string oext = lower_extension(a.output);
  if (oext != ".obj" && oext != ".txt" && oext != ".xy")
    throw InvalidInput(a.output + ": a 2D cage is written as .obj (v/l) or .txt (x y lines)");
  if (!a.overlay.empty() && lower_extension(a.overlay) != ".svg")
    throw InvalidInput(a.overlay + ": the overlay is written as .svg");
  MaskOutlineInfo mask;
  const Polygon2 model = kind == Input2d::Mask ? polygon_from_mask(a.input, &mask) : read_polygon(a.input);
  if (!is_simple_polygon(model)) throw InvalidInput(a.input + ": the polygon crosses itself (a simple polygon is needed)");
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
  Cage2dStats st;
  const Polygon2 cage = build_polygon_cage(model, o, &st);
  const auto tv = std::chrono::steady_clock::now();
  const PolygonCageCheck v = verify_polygon_cage(cage, model);
  const double verify_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
  write_polygon(a.output, cage);
  if (!a.overlay.empty()) {
    write_svg(a.overlay, {{&model, "none", "#8fb8de", 1.0, false}, {&cage, "#1b2a49", "none", 2.0, true}});
  }
  int code = 0;
  nlohmann::json rj = {{"input", a.input},
                       {"dimension", 2},
                       {"input_vertices", st.input_vertices},
                       {"coarse_vertices", st.coarse_vertices},
                       {"cage_vertices", cage.size()},
                       {"collapses", st.collapses},
                       {"rejected_crossing_model", st.rejected_model},
                       {"rejected_self_intersection", st.rejected_self},
                       {"rejected_fold", st.rejected_fold},
                       {"singular_umbrellas", st.singular_edges},
                       {"stuck_edges_pushed", st.stuck_edges},
                       {"stop_reason", st.stop_reason},
                       {"csir", {{"coarse_self_crossings", st.coarse_crossings},
                                 {"lenses_removed", st.csir_lenses},
                                 {"loops_cut", st.csir_kinks},
                                 {"vertices_added", st.csir_added_vertices},
                                 {"fell_back_to_refusal", st.fell_back},
                                 {"fallback_reason", st.fallback_reason}}},
                       {"seconds_build", st.seconds},
                       {"options", {{"sc", o.use_sc}, {"sn", o.use_sn}, {"csir", o.csir}}}};
  if (kind == Input2d::Mask)
    rj["mask"] = {{"width", mask.width}, {"height", mask.height}, {"outlines", mask.loops}, {"dark_foreground", mask.inverted}};
  const PolygonDistances d = polygon_distances(model, cage);
  rj["distances"] = distances_json(d);
  rj["distances"]["area_ratio"] = signed_area(cage) / signed_area(model);
  rj["verification"] = {{"ok", v.ok()},
                        {"verdict", v.verdict()},
                        {"simple", v.simple},
                        {"counter_clockwise", v.ccw},
                        {"meets_model", v.touches_model},
                        {"model_vertices_outside", v.model_vertices_outside},
                        {"seconds", verify_seconds}};
  if (a.verify && !v.ok()) {
    std::fprintf(stderr, "cagebuild: verification failed: %s (cage written anyway for inspection)\n", v.verdict().c_str());
    code = 3;
  }
  rj["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!a.report.empty()) tools::write_report(a.report, rj);
  if (!a.quiet) {
    std::fprintf(stderr, "cagebuild: polygon %zu -> %zu vertices (%s", st.input_vertices, static_cast<std::size_t>(cage.size()),
                 st.stop_reason.c_str());
    if (st.csir_lenses || st.csir_kinks)
      std::fprintf(stderr, "; CSIR removed %zu overlaps and %zu loops, %+ld vertices", st.csir_lenses, st.csir_kinks,
                   st.csir_added_vertices);
    if (st.fell_back) std::fprintf(stderr, "; CSIR gave up (%s), rebuilt refusing overlaps", st.fallback_reason.c_str());
    std::fprintf(stderr, ") in %.2f s -> %s\n", st.seconds, a.output.c_str());
  }
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Build an enveloping cage (seed paper 000: constrained QEM edge collapse + CSIR) of a mesh, a 3DGS "
               "scene, a polygon or a mask outline."};
  std::string input, output, report_path, placement = "qem";
  int vertices = 300;
  double tolerance = std::numeric_limits<double>::infinity();
  bool no_sc = false, no_sn = false, verify = false, quiet = false, no_push = false, no_tighten = false;
  std::string proxy = "auto", region, proxy_out;
  double proxy_offset = 0.01, proxy_step = ProxyOptions{}.step;
  SplatProxyOptions spo;
  spo.core = true;  // the verification needs it
  std::string overlay;
  bool no_csir = false;
  app.add_option("input", input,
                 "closed mesh (.obj .off .ply .stl), 3DGS scene (.ply), polygon (.obj with v/l, .txt x y) or mask image")->required()->check(CLI::ExistingFile);
  app.add_option("--vertices", vertices, "cage vertex count")->check(CLI::Range(3, 10000000));
  app.add_option("--tolerance", tolerance,
                 "stop when the QEM error exceeds this (relative to the squared bbox diagonal)");
  app.add_flag("--no-sc", no_sc, "do not weight errors by the curvature term S_c");
  app.add_flag("--no-sn", no_sn, "do not weight errors by the normal term S_n");
  app.add_option("--placement", placement,
                 "replacing vertex objective: qem (QEM error) or volume (the paper's sum of D(v,f))")
      ->check(CLI::IsMember({"qem", "volume"}));
  app.add_flag("--no-push-out", no_push, "keep faces that touch the input where they are");
  app.add_flag("--no-tighten", no_tighten,
               "3D: skip the tightening pass (vertices moved toward the input where every guarantee still holds)");
  app.add_option("--proxy", proxy,
                 "simplify an outer offset surface of the input instead of the input itself: "
                 "auto (when the input is not a closed, manifold, outward mesh), on, off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_option("--region", region, "partial cage around a region only: sphere:cx,cy,cz,r | box:x0,y0,z0,x1,y1,z1 | "
                                     "plane:nx,ny,nz,d | indices:3,8,12 | indices:FILE (index list or JSON); implies --proxy on");
  app.add_option("--proxy-offset", proxy_offset, "proxy offset, relative to the bounding-box diagonal")
      ->check(CLI::Range(1e-4, 0.5));
  app.add_option("--splat-k", spo.k, "3DGS input: radius of each Gaussian's ellipsoid in standard deviations")
      ->check(CLI::Range(0.1, 10.0));
  app.add_option("--splat-opacity", spo.min_opacity, "3DGS input: ignore Gaussians below this opacity")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--splat-resolution", spo.resolution, "3DGS input: proxy grid steps along the longest side")
      ->check(CLI::Range(8, 1024));
  app.add_option("--overlay", overlay, "2D input: also draw model and cage into this .svg");
  app.add_flag("--no-csir", no_csir,
               "2D input: refuse self-overlaps at collapse time instead of removing them afterwards (CSIR)");
  app.add_option("--proxy-step", proxy_step, "proxy grid step, relative to the proxy offset (smaller: finer, slower)")
      ->check(CLI::Range(0.2, 2.0));
  app.add_option("--proxy-out", proxy_out, "also write the surface that was simplified (proxy) here");
  app.add_option("--splat-offset", spo.offset, "3DGS input: grow the ellipsoid union by this (relative to the diagonal)")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--splat-min-component", spo.min_component_fraction,
                 "3DGS input: drop proxy components holding less than this fraction of the centres")
      ->check(CLI::Range(0.0, 0.99));
  app.add_option("-o,--out", output, "output cage (.obj .off .ply .stl)")->required();
  app.add_flag("--verify", verify, "check every guarantee with exact predicates; exit 3 when one fails");
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("cagebuild", argc, argv, app, [&]() -> int {
    const auto t0 = std::chrono::steady_clock::now();
    if (const Input2d kind = input_kind_2d(input); kind != Input2d::None) {
      if (!region.empty()) throw InvalidInput(input + ": --region is for 3D meshes");
      return run_2d({input, output, report_path, overlay, vertices, tolerance, no_sc, no_sn, no_push, verify, quiet, no_csir},
                    kind);
    }
    if (vertices < 4) throw InvalidInput(input + ": a 3D cage needs at least 4 vertices");
    Mesh mesh;
    nlohmann::json splat_json = nullptr;
    Eigen::MatrixX3d centres;  // 3DGS input: the selected Gaussian centres the cage must contain
    Mesh splat_core;           // 3DGS input: the union of the kσ ellipsoids, not grown by ε
    if (lower_extension(input) == ".ply" && is_gaussian_ply(input)) {
      // A 3DGS scene: the union of the kσ ellipsoids is the closed surface the cage envelops.
      if (!region.empty()) throw InvalidInput(input + ": --region is not supported for 3DGS scenes");
      const auto ts = std::chrono::steady_clock::now();
      const Gaussians g = read_gaussians(input);
      if (!quiet) std::fprintf(stderr, "cagebuild: %lld Gaussians; building the union of %.3g-sigma ellipsoids\n",
                               static_cast<long long>(g.size()), spo.k);
      SplatProxy sp = splat_proxy(g, spo);
      const SplatProxyStats& sps = sp.stats;
      mesh = std::move(sp.surface);
      splat_core = std::move(sp.core);
      centres = std::move(sp.centres);
      if (!proxy_out.empty()) write_mesh(proxy_out, mesh);
      splat_json = {{"gaussians", sps.gaussians},
                    {"selected", sps.selected},
                    {"below_opacity", sps.below_opacity},
                    {"too_large", sps.too_large},
                    {"k", spo.k},
                    {"min_opacity", spo.min_opacity},
                    {"grid_step", sps.step},
                    {"grid_points", sps.grid_points},
                    {"offset", sps.offset},
                    {"components_kept", sps.components_kept},
                    {"nested_components_removed", sps.components_nested},
                    {"small_components_removed", sps.components_small},
                    {"centres_enclosed", centres.rows()},
                    {"centres_in_small_components", sps.centres_dropped},
                    {"proxy_vertices", mesh.V.rows()},
                    {"proxy_faces", mesh.F.rows()},
                    {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count()}};
      if (proxy == "auto") proxy = "off";  // the ellipsoid union is already a clean closed surface
    } else {
      mesh = read_mesh(input);
    }
    if (mesh.F.rows() == 0) throw InvalidInput(input + ": no faces");
    if (!region.empty()) {
      // Partial cage (seed Fig. 12): cage the selected faces only; the patch is open, so it goes
      // through the proxy, and the guarantees are checked against the patch.
      mesh = region_submesh(mesh, select_region(mesh, region));
      proxy = "on";
    }
    const MeshReport rep = check_mesh(mesh);
    const bool clean = rep.is_closed_outward_manifold() && rep.unreferenced_vertices == 0;
    const bool use_proxy = proxy == "on" || (proxy == "auto" && !clean);
    if (!use_proxy && !clean)
      throw InvalidInput(input + ": " + rep.summary() +
                         "; without a proxy cagebuild needs a closed, manifold, outward mesh");
    struct Build {
      Mesh cage;
      CageStats st;
      nlohmann::json proxy = nullptr;
      CageOptions o;
      std::size_t tighten_moves = 0;
      double tighten_seconds = 0;
    };
    std::unique_ptr<tools::Progress> bar;
    auto build = [&](bool use_proxy) {
      Build r;
      Mesh surface = mesh;
      if (use_proxy) {
        if (!quiet) std::fprintf(stderr, "cagebuild: %s; building an offset proxy\n", rep.summary().c_str());
        ProxyOptions po;
        po.offset = proxy_offset;
        po.step = proxy_step;
        ProxyStats ps;
        const auto tp = std::chrono::steady_clock::now();
        surface = offset_proxy(mesh, po, &ps);
        r.proxy = {{"offset", ps.offset},
                   {"grid_step", ps.step},
                   {"grid_points", ps.grid_points},
                   {"components_kept", ps.components_kept},
                   {"inner_components_removed", ps.components_removed},
                   {"vertices", surface.V.rows()},
                   {"faces", surface.F.rows()},
                   {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - tp).count()}};
        if (static_cast<Eigen::Index>(vertices) > surface.V.rows())
          throw InvalidInput(input + ": " + std::to_string(vertices) + " vertices requested but the proxy has only " +
                             std::to_string(surface.V.rows()));
      }
      CageOptions& o = r.o;
      o.target_vertices = vertices;
      o.tolerance = tolerance;
      o.use_sc = !no_sc;
      o.use_sn = !no_sn;
      // With a proxy the cage may touch the proxy (it lies ε outside the input): push out against
      // the input itself afterwards instead.
      o.push_out = !no_push && !use_proxy;
      o.placement = placement == "volume" ? Placement::Volume : Placement::Qem;
      o.progress = [&](std::size_t done, std::size_t total) {
        if (!bar) bar = std::make_unique<tools::Progress>("collapse", total, quiet, "edges");
        bar->update(done);
      };
      if (!proxy_out.empty() && use_proxy) write_mesh(proxy_out, surface);
      r.cage = simplify_envelope(surface, o, &r.st);
      if (bar) bar->finish();
      bar.reset();
      if (use_proxy && !no_push) {
        Eigen::Vector3d lo, hi;
        bounding_box(mesh, lo, hi);
        r.st.stuck_faces += push_out_meeting_faces(r.cage, mesh, 1e-3 * 0.5 * (hi - lo).norm());
      }
      if (!no_tighten) {
        // Against the surface the cage must not cut: the input (through a proxy too), or for a
        // 3DGS scene the ungrown ellipsoid union.
        const Mesh& against = splat_json != nullptr ? splat_core : mesh;
        Eigen::Vector3d lo, hi;
        bounding_box(against, lo, hi);
        const auto tt = std::chrono::steady_clock::now();
        r.tighten_moves = tighten_cage(r.cage, against, 1e-3 * 0.5 * (hi - lo).norm());
        r.tighten_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tt).count();
      }
      r.o.progress = nullptr;
      return r;
    };
    Build built = build(use_proxy);
    std::string fallback;
    std::optional<CageVerification> checked;  // verification of `built.cage`, when already done
    double checked_seconds = 0;
    if (proxy == "auto" && !use_proxy) {
      // A direct cage that breaks a guarantee (thin parts, contacts) is rebuilt from a proxy.
      const auto tv = std::chrono::steady_clock::now();
      const CageVerification v = verify_cage(built.cage, mesh);
      checked = v;
      checked_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
      if (!v.ok()) {
        checked.reset();
        fallback = v.verdict();
        if (!quiet)
          std::fprintf(stderr, "cagebuild: direct cage: %s; rebuilding from an offset proxy\n", fallback.c_str());
        built = build(true);
      }
    }
    Mesh& cage = built.cage;
    CageStats& st = built.st;
    const CageOptions& o = built.o;
    const nlohmann::json& proxy_json = built.proxy;
    nlohmann::json rj = {{"input", input},
                         {"region", region.empty() ? nlohmann::json(nullptr) : nlohmann::json(region)},
                         {"input_vertices", st.input_vertices},
                         {"input_faces", mesh.F.rows()},
                         {"cage_vertices", st.output_vertices},
                         {"cage_faces", cage.F.rows()},
                         {"collapses", st.collapses},
                         {"rejected_link_condition", st.rejected_link},
                         {"rejected_flip", st.rejected_flip},
                         {"rejected_intersection", st.rejected_intersection},
                         {"singular_umbrellas", st.singular_edges},
                         {"stuck_faces_pushed", st.stuck_faces},
                         {"stop_reason", st.stop_reason},
                         {"simplify_seconds", st.seconds},
                         {"tighten_moves", built.tighten_moves},
                         {"tighten_seconds", built.tighten_seconds},
                         {"csir_added_vertices", 0},
                         {"proxy", proxy_json},
                         {"splat_proxy", splat_json},
                         {"direct_cage_failed", fallback.empty() ? nlohmann::json(nullptr) : nlohmann::json(fallback)},
                         {"options", {{"sc", o.use_sc}, {"sn", o.use_sn}, {"placement", placement}}}};
    {
      // Metro-like distances to what the cage must hug: the input (the region's part, for a
      // partial cage) or, for a 3DGS scene, the proxy (the grown union without floaters; the
      // ungrown union still holds the floaters, which the cage leaves out on purpose).
      const Mesh& against = mesh;
      const auto td = std::chrono::steady_clock::now();
      const SurfaceDistances d = surface_distances(against, cage, 100000);
      rj["distances"] = distances_json(d);
      rj["distances"]["to"] = splat_json != nullptr ? "splat proxy (grown ellipsoid union)" : "input";
      rj["distances"]["volume_ratio"] = mesh_volume(cage) / mesh_volume(against);
      rj["distances"]["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - td).count();
    }
    int code = 0;
    if (verify) {
      const auto tv = std::chrono::steady_clock::now();
      // A 3DGS cage may touch the ε-grown proxy it was simplified from; what it must not cut is
      // the union of the ellipsoids itself.
      const CageVerification v = checked ? *checked : verify_cage(cage, splat_json != nullptr ? splat_core : mesh);
      std::size_t centres_outside = 0;
      if (centres.rows() > 0) {
        const Eigen::VectorXd w = winding_numbers(cage, centres);
        centres_outside = static_cast<std::size_t>((w.array() < 0.5).count());
      }
      rj["verification"] = {{"ok", v.ok()},
                            {"verdict", v.verdict()},
                            {"closed", v.closed},
                            {"manifold", v.manifold},
                            {"outward", v.outward},
                            {"self_intersecting", v.self_intersecting},
                            {"intersects_input", v.intersects_input},
                            {"input_vertices_outside", v.vertices_outside},
                            {"gaussian_centres_outside", centres_outside},
                            {"seconds", checked ? checked_seconds
                                                : std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count()}};
      rj["verification"]["ok"] = v.ok() && centres_outside == 0;
      if (!v.ok() || centres_outside) {
        const std::string why = !v.ok() ? v.verdict() : std::to_string(centres_outside) + " Gaussian centres outside the cage";
        std::fprintf(stderr, "cagebuild: verification failed: %s (cage written anyway for inspection)\n", why.c_str());
        code = 3;
      }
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
