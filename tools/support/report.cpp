#include "support/report.h"

#include <cstdio>

namespace sd {
namespace {
template <class D>
nlohmann::json distances(const D& d) {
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
}  // namespace

void to_json(nlohmann::json& j, const SurfaceDistances& d) { j = distances(d); }
void to_json(nlohmann::json& j, const PolygonDistances& d) { j = distances(d); }

void to_json(nlohmann::json& j, const CageVerification& v) {
  j = {{"ok", v.ok()},
       {"verdict", v.verdict()},
       {"closed", v.closed},
       {"manifold", v.manifold},
       {"outward", v.outward},
       {"self_intersecting", v.self_intersecting},
       {"intersects_input", v.intersects_input},
       {"input_vertices_outside", v.vertices_outside}};
}

void to_json(nlohmann::json& j, const ProxyFigures& p) {
  j = {{"offset", p.stats.offset},
       {"grid_step", p.stats.step},
       {"vertex_budget", p.stats.budget},
       {"coarsened", p.stats.coarsened},
       {"grid_points", p.stats.grid_points},
       {"components_kept", p.stats.components_kept},
       {"inner_components_removed", p.stats.components_removed},
       {"closing", p.stats.closing},
       {"closing_points", p.stats.closing_points},
       {"vertices", p.vertices},
       {"faces", p.faces},
       {"seconds", p.seconds}};
}

void to_json(nlohmann::json& j, const PolygonCageCheck& v) {
  j = {{"ok", v.ok()},
       {"verdict", v.verdict()},
       {"simple", v.simple},
       {"counter_clockwise", v.ccw},
       {"meets_model", v.touches_model},
       {"model_vertices_outside", v.model_vertices_outside}};
}

void to_json(nlohmann::json& j, const Cage2dStats& s) {
  j = {{"input_vertices", s.input_vertices},
       {"coarse_vertices", s.coarse_vertices},
       {"collapses", s.collapses},
       {"rejected_crossing_model", s.rejected_model},
       {"rejected_self_intersection", s.rejected_self},
       {"rejected_fold", s.rejected_fold},
       {"singular_umbrellas", s.singular_edges},
       {"stuck_edges_pushed", s.stuck_edges},
       {"stop_reason", s.stop_reason},
       {"csir",
        {{"coarse_self_crossings", s.coarse_crossings},
         {"lenses_removed", s.csir_lenses},
         {"loops_cut", s.csir_kinks},
         {"vertices_added", s.csir_added_vertices},
         {"fell_back_to_refusal", s.fell_back},
         {"fallback_reason", s.fallback_reason}}},
       {"seconds_build", s.seconds}};
}

void to_json(nlohmann::json& j, const GridBindingStats& s) {
  j = {{"cells", s.cells},
       {"cells_interpolated", s.cells_interpolated},
       {"cell_size", s.cell_size},
       {"nodes", s.nodes},
       {"coefficients", s.coefficients},
       {"gaussians_interpolated", s.points_interpolated},
       {"gaussians_exact", s.points_exact},
       {"estimated_max_position_error", s.max_position_error},
       {"estimated_max_jacobian_error", s.max_jacobian_error},
       {"bytes", s.bytes},
       {"seconds", s.seconds}};
}

void to_json(nlohmann::json& j, const DeformStats& s) {
  j = {{"gaussians", s.gaussians},
       {"inside", s.inside},
       {"outside_kept", s.outside_kept},
       {"outside_deformed", s.outside_deformed},
       {"dropped", s.dropped},
       {"moved", s.moved},
       {"inverted", s.inverted},
       {"det_j", {{"min", s.det_min}, {"max", s.det_max}}},
       {"displacement", {{"max", s.displacement_max}, {"mean", s.displacement_mean}}}};
}

void to_json(nlohmann::json& j, const WriteSummary& s) {
  j = {
      {"format", s.format}, {"bytes", s.bytes}, {"lossy", s.lossy}, {"reordered", s.reordered}, {"dropped", s.dropped}};
  if (s.lossy)
    j["errors"] = {{"position", s.position},
                   {"position_relative", s.position_relative},
                   {"rotation_deg", s.rotation_deg},
                   {"log_scale", s.log_scale},
                   {"opacity", s.opacity},
                   {"colour", s.colour},
                   {"sh_rest", s.sh_rest}};
}

namespace tools {

WriteSummary write_scene(const std::filesystem::path& path, const Gaussians& g, const char* tool, bool quiet) {
  const WriteSummary s = write_gaussians(path, g);
  if (!quiet && (s.lossy || !s.dropped.empty()))
    std::fprintf(stderr, "%s: %s: %s\n", tool, path.string().c_str(), s.describe().c_str());
  return s;
}

nlohmann::json built_cage_json(const BuiltCage& c) {
  const CageStats& st = c.simplify;
  nlohmann::json j = {{"input_vertices", st.input_vertices},
                      {"cage_vertices", st.output_vertices},
                      {"cage_faces", c.cage.F.rows()},
                      {"collapses", st.collapses},
                      {"rejected_link_condition", st.rejected_link},
                      {"rejected_flip", st.rejected_flip},
                      {"rejected_intersection", st.rejected_intersection},
                      {"singular_umbrellas", st.singular_edges},
                      {"far_placements", st.far_placements},
                      {"fallback_collapses", st.fallback_collapses},
                      {"reach_tail_from", st.reach_tail_from},
                      {"reach_ordered_collapses", st.reach_ordered},
                      {"stuck_faces_pushed", st.stuck_faces},
                      {"stop_reason", st.stop_reason},
                      {"simplify_seconds", st.seconds},
                      {"tighten_moves", c.tighten_moves},
                      {"tighten_seconds", c.tighten_seconds},
                      {"csir_added_vertices", 0},
                      {"proxy", c.proxy ? nlohmann::json(*c.proxy) : nlohmann::json(nullptr)},
                      {"direct_cage_failed",
                       c.direct_cage_failed.empty() ? nlohmann::json(nullptr) : nlohmann::json(c.direct_cage_failed)}};
  if (c.distances) {
    j["distances"] = *c.distances;
    j["distances"]["volume_ratio"] = c.volume_ratio;
    j["distances"]["seconds"] = c.distance_seconds;
  }
  if (c.verification) {
    j["verification"] = *c.verification;
    j["verification"]["gaussian_centres_outside"] = c.points_outside;
    j["verification"]["seconds"] = c.verify_seconds;
    j["verification"]["ok"] = c.ok();
  }
  return j;
}

nlohmann::json splat_proxy_json(const SplatProxyStats& s, const SplatProxyOptions& o, std::size_t centres_enclosed,
                                double seconds) {
  return {{"gaussians", s.gaussians},
          {"selected", s.selected},
          {"below_opacity", s.below_opacity},
          {"too_large", s.too_large},
          {"fringe", s.fringe},
          {"sparse", s.sparse},
          {"robust_box",
           {{s.robust_lo.x(), s.robust_lo.y(), s.robust_lo.z()}, {s.robust_hi.x(), s.robust_hi.y(), s.robust_hi.z()}}},
          {"closing", s.closing},
          {"closing_grid_points", s.closing_points},
          {"k", o.k},
          {"min_opacity", o.min_opacity},
          {"grid_step", s.step},
          {"surface_coarsening", s.coarsen},
          {"surface_grid_step", s.step * s.coarsen},
          {"surface_level", s.surface_level},
          {"vertex_budget", s.vertex_budget},
          {"grid_points", s.grid_points},
          {"offset", s.offset},
          {"components_kept", s.components_kept},
          {"nested_components_removed", s.components_nested},
          {"small_components_removed", s.components_small},
          {"centres_enclosed", centres_enclosed},
          {"centres_in_small_components", s.centres_dropped},
          {"proxy_vertices", s.surface_vertices},
          {"proxy_faces", s.surface_faces},
          {"seconds", seconds}};
}

}  // namespace tools
}  // namespace sd
