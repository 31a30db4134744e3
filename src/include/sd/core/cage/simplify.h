#pragma once
/// \file Automatic cage building: the simplification step of the seed paper
/// ([seed-cage] §3.1) — QEM edge collapse whose replacing vertex solves a small
/// QP so that the new vertex umbrella covers the old edge umbrella, ordered by S_c · S_n · E.
///
/// The simplification step (§3.1.1–3.1.4) for closed 2-manifold triangle meshes, with collapses
/// refused when the new umbrella would intersect a non-adjacent cage face (exact predicates,
/// grid-accelerated) and an exact push-out of faces touching the input. In 3D, refusing such
/// collapses takes the place of the paper's self-intersection removal (§3.2), which lives with
/// the 2D polygons (polygon/cage2d.h). The whole pipeline — messy input through proxies (proxy.h),
/// partial cages (region.h), tightening and verification — is build_cage (build.h).
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <functional>
#include <limits>
#include <string>

namespace sd {

/// Replacing-vertex objective of (3).
enum class Placement {
  Qem,     ///< min x̄ᵀ(Q_i+Q_j)x̄ (as the issue and [seed-cage] describe), + regularizer
  Volume,  ///< min Σ_f D(x, f): the paper's formula (3) read literally (a linear objective), + regularizer
};

/// Options of the enveloping collapse.
struct CageOptions {
  int target_vertices = 300;  ///< stop when the cage has this many vertices
  /// Stop when the next collapse's QEM error exceeds this (in squared units of the bounding-box
  /// diagonal; infinity: no error stop).
  double tolerance = std::numeric_limits<double>::infinity();
  bool use_sc = true;  ///< multiply the error by S_c (formula 4)
  bool use_sn = true;  ///< multiply the error by S_n (formula 5)
  Placement placement = Placement::Qem;
  /// false: plain QEM simplification (no half-space constraints, no intersection refusal, no
  /// push-out) — the baseline the benchmark compares against.
  bool enveloping = true;
  double regularizer = 1e-6;  ///< weight of ‖x − edge midpoint‖², relative to the quadric's scale
  /// Far placements: a QP optimum farther from the old umbrella (its nearest face) than this
  /// times the umbrella's radius (from the edge midpoint) — what thin, noisy umbrellas give — is
  /// replaced by the feasible point nearest the edge midpoint, and the collapse waits until every
  /// ordinary one is done (it is the fallback before "no valid collapse left"), farthest last.
  /// As the 2D path does for end caps (¾ of the umbrella there too). 0: off.
  double far_placement = 0.75;
  /// The tail (not in the seed paper): once the collapse is down to this many times the target
  /// vertex count, edges are ordered by their *reach* instead of S_c·S_n·QEM — how far the new
  /// umbrella would lie from the input (sampled at the new vertex, each new face's centroid and
  /// the midpoint of each new spoke; closest points on the input). The last collapses are the
  /// ones that bridge concavities with tents; ordered by reach they go where the cage stays
  /// close (300-vertex cages of the shared meshes: Hausdorff 0.57–0.75× the paper's order). The
  /// placement and every constraint stay the same. 0: the paper's order throughout; negative:
  /// automatic — 2, except that build_cage makes it 0 for a cage simplified from a proxy and
  /// build_splat_cage for a 3DGS scene: there the farthest distance is the input's (or the
  /// content's) to the cage — inner parts, gaps the closing filled — which reach does not see, and
  /// the tail only shuffled the figures (truck, cow, bulba, flat captures).
  double reach_tail = -1;
  bool push_out = true;         ///< push stuck faces outward (3.1.4)
  double push_distance = 1e-3;  ///< × bounding-box radius (the paper's 1/1000)
  /// After every collapse, check that all input vertices are still inside the cage (winding
  /// number); throws std::logic_error on failure. O(V·F) per collapse: for tests on small meshes.
  bool debug_check_enclosure = false;
  std::function<void(std::size_t done, std::size_t total)> progress;  ///< collapses done / planned
};

/// What the collapse did: counts of collapses and refusals, why it stopped, time.
struct CageStats {
  std::size_t input_vertices = 0, output_vertices = 0, collapses = 0;
  std::size_t rejected_link = 0;          ///< candidates refused by the link condition
  std::size_t rejected_flip = 0;          ///< refused because a face would flip or degenerate
  std::size_t rejected_intersection = 0;  ///< refused because the new umbrella would hit another cage face
  std::size_t singular_edges = 0;         ///< edges whose QP had no solution (infinite error)
  std::size_t far_placements = 0;         ///< evaluations whose QP optimum was far (CageOptions::far_placement)
  std::size_t fallback_collapses = 0;     ///< collapses made with the fallback placement
  std::size_t reach_tail_from = 0;        ///< vertex count at which the reach order began (0: never)
  std::size_t reach_ordered = 0;          ///< collapses made in the reach order
  std::size_t stuck_faces = 0;            ///< faces pushed out (3.1.4)
  std::string stop_reason;                ///< "target reached", "tolerance reached", "no valid collapse left"
  double seconds = 0;
};

/// A cage and the figures of its collapse.
struct SimplifiedCage {
  Mesh cage;
  CageStats stats;
};

/// Builds an enveloping coarse cage of `input` (closed, 2-manifold, consistently oriented
/// outward; throws InvalidInput otherwise). The result is closed, manifold and outward; each
/// collapse keeps the input inside locally (the new umbrella covers the old one) and is refused
/// when it would make the cage intersect itself away from the umbrella. Verify the result with
/// verify_cage (cage/verify.h): adjacent-face folds and residual contacts are not excluded yet.
SimplifiedCage simplify_envelope(const Mesh& input, const CageOptions& options);

}  // namespace sd
