#pragma once
// The tools' JSON reports, built in one place from the library's result structs (so every tool
// names a figure the same way). Key names are part of the tools' interface: scripts read them.
#include <sd/core/cage/build.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/polygon/cage2d.h>
#include <sd/core/polygon/polygon.h>
#include <sd/splat/deform.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_proxy.h>

#include <nlohmann/json.hpp>

namespace sd {

/// hausdorff, mean, rms, input_to_cage_max, cage_to_input_max, diagonal and the *_relative figures
/// (one-sided maxima A→B and B→A, symmetric figures, and the same relative to A's diagonal).
void to_json(nlohmann::json& j, const SurfaceDistances& d);
void to_json(nlohmann::json& j, const PolygonDistances& d);
/// ok, verdict, closed, manifold, outward, self_intersecting, intersects_input, input_vertices_outside.
void to_json(nlohmann::json& j, const CageVerification& v);
/// offset, grid_step, grid_points, components_kept, inner_components_removed, closing (absolute
/// radius), closing_points, vertices, faces, seconds.
void to_json(nlohmann::json& j, const ProxyFigures& p);
/// ok, verdict, simple, counter_clockwise, meets_model, model_vertices_outside.
void to_json(nlohmann::json& j, const PolygonCageCheck& v);
/// The counters of a 2D build (collapses, refusals, CSIR block, stop reason, seconds_build).
void to_json(nlohmann::json& j, const Cage2dStats& s);
/// Counts, det J range, displacement and binding block of a deformation.
void to_json(nlohmann::json& j, const DeformStats& s);
/// A grid binding's figures (splatdeform --binding grid: the report's binding.grid).
void to_json(nlohmann::json& j, const GridBindingStats& s);
/// format, bytes, lossy, reordered, dropped and (lossy formats) the largest errors measured by
/// reading the file back: position, position_relative, rotation_deg, log_scale, opacity, colour, sh_rest.
void to_json(nlohmann::json& j, const WriteSummary& s);

namespace tools {

/// Writes a scene in the format its extension names (write_gaussians) and, for a lossy format,
/// says on stderr what was lost ("<tool>: out.spz: spz, … largest errors …") unless quiet.
/// Returns the summary for the report.
WriteSummary write_scene(const std::filesystem::path& path, const Gaussians& g, const char* tool, bool quiet);

/// cagebuild's 3D report body: input_vertices, cage_vertices/faces, the collapse counters,
/// stop_reason, simplify/tighten figures, proxy (or null), direct_cage_failed (or null),
/// distances (with volume_ratio, when measured) and verification (when verified; `ok` also
/// requires every enclosed point inside, gaussian_centres_outside counts them).
nlohmann::json built_cage_json(const BuiltCage& c);

/// The splat proxy block of cagebuild's report.
nlohmann::json splat_proxy_json(const SplatProxyStats& s, const SplatProxyOptions& o, std::size_t centres_enclosed,
                                double seconds);

}  // namespace tools
}  // namespace sd
