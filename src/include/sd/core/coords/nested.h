#pragma once
/// \file Nested-cage edits as maps of space ([cage-filtering] §4, Li & Pan 2023: an inner cage encloses
/// what is edited, an outer cage bounds the space that adjusts), with arbitrary closed cages and
/// cage coordinates ([mvc] or [green]) instead of two boxes and a Delaunay interpolation.
///
/// The forward map f (what explicit geometry, splats, uses), in the displacement form of
/// binding.h (an unchanged cage moves nothing, to the bit):
///  - outside the outer cage: the identity;
///  - inside the rest inner cage: f(x) = x + Σ c_j(x) Δ_j, the coordinates w.r.t. the rest inner
///    cage applied to the edited one;
///  - in the shell between them, *continuous* mode: the same with the coordinates w.r.t. the
///    shell cage — the outer cage plus the rest inner cage with its faces flipped, a closed
///    two-component surface bounding the shell — applied to (outer, edited inner): mean value
///    coordinates interpolate on the boundary faces, so f is continuous across both boundaries
///    and the identity on the outer one; *discrete* mode: the identity (only the part moves).
/// The inverse g = f⁻¹ (what fields use: a sample y of edited space is looked up at g(y)) is
/// seeded by the coordinates w.r.t. the *edited* cages applied to the rest ones (Xu & Harada
/// 2022) and refined by Newton on f with its Jacobian until f(g(y)) = y to `tolerance` × the
/// outer cage's bounding-box diagonal: the seed alone is a different map. In discrete mode, a y
/// inside the rest inner cage but outside the edited one is vacated (nothing maps there).
///
/// Jacobians: exact for mean value coordinates (their analytic gradients), central differences at
/// 1e-6 of the cage size for Green coordinates (as the Green binding). Green coordinates do not
/// interpolate on the cage, so with them the inner and shell pieces of the continuous map do not
/// meet exactly on the inner boundary: a thin layer of edited space along the part is covered
/// twice or not at all (there the inverse reports no convergence). Mean value coordinates are the
/// default. Either kind can fold (det J ≤ 0) when the edit is large for the shell between the
/// cages — 30° of turn next to a sphere did, 12° did not — and f then has no single inverse there;
/// a larger outer cage spreads the deformation.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/kind.h>
#include <sd/core/mesh/mesh.h>

#include <functional>
#include <memory>
#include <string>

namespace sd {

enum class NestedMode {
  Continuous,  ///< the shell between the cages deforms smoothly
  Discrete,    ///< only what the inner cage holds moves; the space it leaves is empty
};

struct NestedCageOptions {
  NestedMode mode = NestedMode::Continuous;
  Coords coords = Coords::Mvc;
  std::string name = "edit";  ///< names the edit in messages ("edits[0]")
  double tolerance = 1e-9;    ///< Newton stops at |f(x) − y| ≤ tolerance × scale()
  int max_iterations = 30;
};

/// One nested-cage edit: a rest inner cage, its edited vertices, an outer cage.
class NestedCageMap {
 public:
  /// Checks the cages (closed, manifold, outward, not self-intersecting), that `inner_target` has
  /// the inner cage's vertex count, and that the outer cage strictly contains the inner cage and,
  /// in continuous mode, the edited one; InvalidInput naming options.name and the problem
  /// ("edits[0].outer: outer cage does not strictly contain the inner cage (12 inner vertices outside)").
  NestedCageMap(const Mesh& inner, const Eigen::MatrixX3d& inner_target, const Mesh& outer,
                const NestedCageOptions& options = {});
  ~NestedCageMap();
  NestedCageMap(NestedCageMap&&) noexcept;
  NestedCageMap& operator=(NestedCageMap&&) noexcept;

  const NestedCageOptions& options() const;
  /// The outer cage's bounding-box diagonal (the unit of the tolerances).
  double scale() const;
  /// Axis-aligned bounds of the outer cage: outside them f and g are the identity.
  Eigen::Vector3d lo() const;
  Eigen::Vector3d hi() const;

  enum class Region { Outside, Shell, Inner };
  /// Where a rest-space point lies.
  Region region(const Eigen::Vector3d& x) const;

  /// f(x), and its Jacobian when J is not null (the identity where f is).
  Eigen::Vector3d forward(const Eigen::Vector3d& x, Eigen::Matrix3d* J = nullptr) const;

  struct Inverse {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();      ///< g(y) (y itself where nothing moves, or when vacated)
    Region region = Region::Outside;                  ///< the piece of f that maps x to y
    int iterations = 0;                               ///< Newton iterations
    bool converged = true;                            ///< |f(x) − y| ≤ tolerance × scale()
    bool vacated = false;                             ///< discrete mode: y was left empty by the edit
    Eigen::Matrix3d J = Eigen::Matrix3d::Identity();  ///< f's Jacobian at x (Newton's last one; I where nothing moves)
  };
  /// g(y) = f⁻¹(y).
  Inverse inverse(const Eigen::Vector3d& y) const;

  /// Whether the edit moves anything (false when the edited inner cage is the rest one).
  bool moves() const;

  /// The edit's coordinates at rest-space `points` as a binding over the inner cage's vertices,
  /// so that f(x) = x + Σ_j c_j(x) Δ_j and its Jacobian I + Σ_j Δ_j ∇c_j(x)ᵀ for *any* edited
  /// inner cage (Δ = edited − rest inner vertices; same cages and mode), to the binding's float
  /// precision — f is linear in the edited vertices: inside the rest inner cage, the inner cage's
  /// coordinates; in the shell (continuous mode), the shell cage's coordinates of the inner
  /// vertices (the outer cage's do not move). The inside flag is 1 where f moves points (the inner
  /// region; the shell too in continuous mode), 0 elsewhere. What fitting the inner cage of an
  /// edit binds (cagefit --edit). Mean value coordinates only (InvalidInput for Green).
  CageBinding bind(const Eigen::Ref<const Eigen::MatrixX3d>& points,
                   const std::function<void(std::size_t, std::size_t)>& progress = {}) const;

 private:
  friend class NestedInverseGrid;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct InverseGridOptions {
  int resolution = 96;      ///< cells along each axis of the outer cage's bounding box
  double tolerance = 1e-4;  ///< trilinear lookups only where their estimated error is below this × scale()
  /// When set, only cells for which this returns true (given a cell's bounds) are precomputed;
  /// lookups elsewhere ask for the exact inverse. (The field warp passes the edited occupancy.)
  std::function<bool(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi)> needed;
};

/// The inverse map precomputed on a grid over the outer cage's bounding box (what `--warp grid`
/// uses): at every node, g(y) by Newton (each node seeded from its neighbours' solutions along
/// the grid line, 1e-7 × scale) and the turn Rᵀ of f's Jacobian there (a quaternion).
///  - Cells that a cage surface of the edit's inverse crosses (the edited inner cage and the outer
///    one; discrete mode: the edited and rest inner cages) are never interpolated: g is only C⁰
///    (or discontinuous) across them. A lookup there finds its region by point tests against the
///    surfaces that cross the cell and solves g(y) by Newton on that region's piece of f, seeded
///    by the cell's corners of that region (Solved), to half the tolerance.
///  - The other cells take the region of their connected component (one exact classification
///    each). A cell is interpolated where the error of trilinear interpolation, estimated from
///    the second differences of g at its corners, is below the tolerance; where it is above, the
///    interpolated point is polished by Newton on the cell's piece (Polished: usually one
///    evaluation of cage coordinates with gradients).
///  - Cells outside the `needed` mask, and cells none of whose corners of the lookup's region
///    could be solved, answer Exact: the caller evaluates inverse().
/// So a lookup costs a trilinear interpolation (no cage coordinates) wherever g is smooth enough
/// for the tolerance, about one coordinate evaluation where it bends faster, and one or two plus
/// a point test next to the cages.
class NestedInverseGrid {
 public:
  /// `map` must outlive the grid (moving it is fine).
  NestedInverseGrid(const NestedCageMap& map, const InverseGridOptions& options = {});
  ~NestedInverseGrid();
  NestedInverseGrid(NestedInverseGrid&&) noexcept;
  NestedInverseGrid& operator=(NestedInverseGrid&&) noexcept;

  /// Moved: interpolated; Polished: interpolated, then Newton; Solved: next to a cage, region by
  /// point tests and Newton on its piece from the cell's corners; Exact: call inverse().
  enum class Answer { Unmoved, Vacated, Moved, Polished, Solved, Exact };
  struct Lookup {
    Answer answer = Answer::Unmoved;
    Eigen::Vector3d x = Eigen::Vector3d::Zero();       ///< g(y) when Moved, Polished or Solved
    Eigen::Matrix3d Rt = Eigen::Matrix3d::Identity();  ///< Rᵀ, R the rotation of f's Jacobian at g(y) (interpolated)
  };
  Lookup lookup(const Eigen::Vector3d& y) const;

  struct Stats {
    int resolution = 0;
    std::size_t nodes_solved = 0;        ///< nodes where Newton ran
    std::size_t nodes_unconverged = 0;   ///< of those, not converged (their cells are left exact)
    std::size_t evaluations = 0;         ///< evaluations of f (with its Jacobian) while solving them
    std::size_t cells = 0;               ///< cells in the grid
    std::size_t cells_needed = 0;        ///< cells the `needed` mask kept
    std::size_t cells_interpolated = 0;  ///< cells lookup() interpolates
    std::size_t cells_polished = 0;      ///< cells it interpolates and then polishes
    std::size_t cells_surface =
        0;  ///< cells a cage surface crosses (region tests and Newton per lookup; the rest answer Exact)
    double max_error_estimate = 0;    ///< largest accepted estimate, × scale()
    double det_min = 1, det_max = 1;  ///< det of f's Jacobian over the solved nodes
    double seconds = 0;               ///< build time
  };
  const Stats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sd
