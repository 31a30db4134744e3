#pragma once
/// \file Cages of 2D polygons: the seed paper's method ([seed-cage] §3.1–3.2)
/// with edges instead of triangles.
///
/// Simplification: every vertex carries a 2D quadric (homogeneous 3×3, length-weighted lines of
/// its model edges); collapsing the edge (v_i, v_j) replaces its edge umbrella (the edges
/// (v_p, v_i), (v_i, v_j), (v_j, v_q)) by the vertex umbrella (v_p, x), (x, v_q), with x the QP
/// solution min x̄ᵀ(Q_i+Q_j)x̄ s.t. D(x, f) ≥ 0 for the three umbrella edges (formula 3), ordered
/// by S_c·S_n·E (formulas 4, 5; Laplacian C(v) = v − (v_p + v_q)/2; S_n over the two new edges).
/// A collapse whose new edges would cross the model is refused (so cage and model never cross);
/// cage self-overlaps are allowed, as in the paper, and removed afterwards by CSIR (3.2):
/// for each overlap lens Ω = C_l ∩ C_r bounded by two cage chains meeting at p_u and p_d, a
/// constrained Delaunay triangulation of ∂Ω gives the strip of triangles Δ l_i p r_i from p_u to
/// p_d, the two broken lines through u_i = l_i(1−t) + r_i t for t = 1/3 and 2/3 replace the two
/// chains, and p_u, p_d are split into two vertices each (moved apart by a small δ into their own
/// sides). Because collapses never cross the model, Ω holds no part of it (Ω = C_l ∩ C_r). The
/// triangulation is constrained so that every triangle lies in Ω, which the paper's proof needs.
/// Small self-loops ("kinks", one crossing) are cut off at the crossing.
/// When CSIR meets a configuration it does not cover (a lens with model inside, nested
/// overlaps), the cage is rebuilt with self-overlaps refused at collapse time (reported).
#include <sd/core/polygon/polygon.h>

#include <cstddef>
#include <limits>
#include <string>

namespace sd {

/// Options of the 2D cage builder.
struct Cage2dOptions {
  int target_vertices = 30;
  double tolerance = std::numeric_limits<double>::infinity();  ///< QEM error stop (× squared diagonal)
  bool use_sc = true, use_sn = true;
  /// true: the paper's way (self-overlaps allowed, then CSIR); false: refuse them at collapse time.
  bool csir = true;
  bool push_out = true;
  double push_distance = 1e-3;  ///< × bounding-box radius (3.1.4)
  double regularizer = 1e-6;
};

/// What the 2D builder did: collapses, refusals, CSIR figures, why it stopped.
struct Cage2dStats {
  std::size_t input_vertices = 0, coarse_vertices = 0, output_vertices = 0, collapses = 0;
  std::size_t rejected_model = 0;    ///< collapses refused because a new edge would cross the model
  std::size_t rejected_self = 0;     ///< refused because a new edge would cross the cage (csir = false)
  std::size_t rejected_fold = 0;     ///< refused: degenerate or folded new edges
  std::size_t singular_edges = 0;    ///< QPs without solution (infinite error)
  std::size_t stuck_edges = 0;       ///< edge pushes of the push-out
  std::size_t coarse_crossings = 0;  ///< self-crossings of the coarse cage
  std::size_t csir_lenses = 0, csir_kinks = 0;
  long csir_added_vertices = 0;  ///< vertices CSIR added (split p_u/p_d, broken lines) minus removed
  bool fell_back = false;        ///< CSIR could not finish; rebuilt with self-overlaps refused
  std::string fallback_reason;
  std::string stop_reason;
  double seconds = 0;
};

/// A polygon cage and the figures of its construction.
struct PolygonCage {
  Polygon2 cage;
  Cage2dStats stats;
};

/// The coarse cage (simplification and push-out only; may overlap itself when options.csir).
PolygonCage simplify_polygon_envelope(const Polygon2& model, const Cage2dOptions& options);

/// What CSIR did to a coarse cage.
struct CsirRepair {
  Polygon2 cage;                     ///< the repaired cage (when ok)
  bool ok = false;                   ///< every self-crossing removed
  std::string why;                   ///< what stopped it otherwise
  std::size_t coarse_crossings = 0;  ///< self-crossings of the cage it was given
  std::size_t lenses = 0, loops = 0;
  long added_vertices = 0;  ///< vertices added minus removed (when ok)
};

/// CSIR ([seed-cage] §3.2) on `cage` around `model`.
CsirRepair remove_polygon_self_intersections(const Polygon2& cage, const Polygon2& model);

/// The whole method: simplification, push-out, CSIR, and the fallback described above.
PolygonCage build_polygon_cage(const Polygon2& model, const Cage2dOptions& options);

/// The guarantees of a polygon cage, each decided with exact predicates.
struct PolygonCageCheck {
  bool simple = false;        ///< no two edges meet except consecutive ones at their vertex
  bool ccw = false;           ///< positive area
  bool touches_model = true;  ///< some cage edge meets some model edge (touching counts)
  std::size_t model_vertices_outside = 0;
  std::size_t self_crossings = 0;  ///< pairs of non-adjacent cage edges that meet
  bool ok() const { return simple && ccw && !touches_model && model_vertices_outside == 0; }
  std::string verdict() const;
};

/// Exact-predicate check (CGAL) of a polygon cage against its model.
PolygonCageCheck verify_polygon_cage(const Polygon2& cage, const Polygon2& model);

/// Exact count of pairs of non-adjacent edges of `p` that meet.
std::size_t polygon_self_crossings(const Polygon2& p);

namespace detail {
/// The broken lines of Theorem 1: `boundary` is ∂Ω, counter-clockwise, a simple polygon with
/// p_u = boundary[0] and p_d = boundary[pd]. For each t in `ts`, fills the interior points of R
/// from p_u to p_d (the vertices u_i). Returns false if the triangulation does not give a strip.
bool csir_broken_lines(const std::vector<Eigen::Vector2d>& boundary, std::size_t pd, const std::vector<double>& ts,
                       std::vector<std::vector<Eigen::Vector2d>>& lines);
/// A point strictly inside a simple polygon (centroid of a constrained-Delaunay triangle).
bool interior_point(const std::vector<Eigen::Vector2d>& loop, Eigen::Vector2d& p);
}  // namespace detail

}  // namespace sd
