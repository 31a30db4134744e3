#pragma once
/// \file Nested-cage edits applied to a trained radiance field ([cage-filtering] §4; Xu & Harada 2022 warp
/// samples instead of editing geometry): a sample y of edited space is looked up in the canonical
/// field at g(y), the inverse of the edits' forward maps (coords/nested.h: exact inverses, so the
/// same edit gives the same geometry on splats and on fields), edits undone last to first.
///  - View directions turn with the part: the colour is evaluated with R(g(y))ᵀ·d, R the rotation
///    of the polar decomposition of f's Jacobian (the splats' SH rotation, on fields).
///  - Discrete mode's vacated samples are empty (density 0).
///  - `use_grid` precomputes the inverses on grids (nested.h's NestedInverseGrid, --warp grid).
///  - The edited field gets its own occupancy grid (edited_occupancy): every occupied canonical
///    cell pushed forward through the edits, 3³ points a cell; cells outside every outer cage's
///    box keep their canonical state.
/// Where nothing moves (outside every outer cage, an identity edit), samples, directions and
/// occupancy are left exactly as they were: an identity edit renders to the bit as no edit.
/// Fields with an outer region (scene contraction) are edited inside their scene box: samples
/// there are warped in world coordinates, the contracted space beyond is left as it is.
#include <sd/core/coords/nested.h>
#include <sd/radiance/occupancy.h>
#include <sd/splat/gaussians.h>
#include <tbb/enumerable_thread_specific.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace sd {

class NerfModel;

/// Counts of the samples one edit of a warp looked at (every pull counts into its thread's own
/// copy, so threads share no counters; FieldWarp::stats adds them up).
struct alignas(64) WarpStats {       // (a cache line of its own: threads never share one)
  std::uint64_t pulled = 0;          ///< samples inside the edit's outer cage's box
  std::uint64_t moved = 0;           ///< of those, samples the edit moved
  std::uint64_t vacated = 0;         ///< empty: left by a discrete edit
  std::uint64_t from_grid = 0;       ///< answered by the precomputed grid (use_grid)
  std::uint64_t polished = 0;        ///< of those, interpolated and polished by Newton steps
  std::uint64_t solved = 0;          ///< of those, next to a cage: Newton on its piece from the cell's corners
  std::uint64_t exact = 0;           ///< inverted exactly (Newton per sample)
  std::uint64_t iterations = 0;      ///< Newton iterations, the exact samples together
  std::uint64_t max_iterations = 0;  ///< the most one sample took
  std::uint64_t non_converged = 0;   ///< samples whose inverse did not converge
  std::uint64_t folded = 0;  ///< exact samples whose inverse converged where det J ≤ 0 (the edit folds space there)
  double det_min = 1, det_max = 1;  ///< det of f's Jacobian over the exact samples that moved (converged)
  void add(const WarpStats& o);
};

/// A sequence of nested-cage edits as a warp of sample positions and directions.
class FieldWarp {
 public:
  /// The edits in the order they apply, each to the result of the previous (world coordinates).
  explicit FieldWarp(std::vector<NestedCageMap> edits);

  struct Pulled {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();       ///< canonical position
    Eigen::Matrix3d Rt = Eigen::Matrix3d::Identity();  ///< turns an edited view direction into a canonical one
    bool moved = false;                                ///< x ≠ y or Rt ≠ I
    bool empty = false;                                ///< vacated: no density here
  };
  /// The canonical point and direction turn of an edited-space point y (updates stats()).
  Pulled pull(const Eigen::Vector3d& y) const;
  /// f: the edits applied in order to a canonical point.
  Eigen::Vector3d push(const Eigen::Vector3d& x) const;

  /// Precomputes each edit's inverse on a grid (--warp grid; NestedInverseGrid): samples in
  /// smooth cells are then interpolated, the others inverted exactly as before. With `model` and
  /// `occupancy` (the edited field's grid), the last edit's grid covers only cells near occupied
  /// space (the only ones rendering samples), the others all of their box.
  void use_grid(const InverseGridOptions& options, const NerfModel* model = nullptr,
                const OccupancyGrid* occupancy = nullptr);
  /// The grid of edit k, when use_grid built one.
  const NestedInverseGrid* grid(std::size_t k) const { return k < grids_.size() ? &grids_[k] : nullptr; }

  const std::vector<NestedCageMap>& edits() const { return edits_; }
  /// The counts of edit k, all threads' pulls so far together (call it between renders, not
  /// during one).
  WarpStats stats(std::size_t k) const;

 private:
  std::vector<NestedCageMap> edits_;
  std::vector<NestedInverseGrid> grids_;
  mutable tbb::enumerable_thread_specific<std::vector<WarpStats>> stats_;  // per thread, per edit
};

/// The centres of the model's occupied cells inside its scene box in world coordinates (the box
/// corners when none is occupied): what an orbit around the field frames.
Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> occupied_points(const NerfModel& model);

/// The occupied cells inside the scene box as round Gaussians (centre, half a cell across, opaque):
/// the field's content for the splat cage builder (edit files' auto inner cages).
Gaussians occupied_gaussians(const NerfModel& model);

/// The field's density as Gaussians, for silhouettes (cagefit of an edit on a field): in every
/// occupied cell of the scene box, `subdivisions`³ sub-cell centres, each a round Gaussian of
/// standard deviation 0.6 of the sub-cell size h whose opacity a = 1 − exp(−σ·h·h²/(2π·(0.6h)²))
/// makes a lattice of them as opaque as the field along a ray (the optical depth σ·h per sub-cell
/// of a ray, spread over the Gaussian's 2π s² footprint), capped at 0.99; those under 1/255 are
/// left out. Render them antialiased (mip-splatting's opacity compensation): a Gaussian smaller
/// than the rasterizer's 0.3-pixel dilation then keeps its footprint's integral, which the
/// opacity above assumes. Pushed through an edit's forward map (splat deformation), their
/// silhouette is the edited field's to within about a cell (IoU 0.95 at 64 pixels on a small
/// trained field, tests); more subdivisions make Gaussians that fall under the rasterizer's
/// 1/255 cut-off at low resolutions.
Gaussians density_gaussians(const NerfModel& model, int subdivisions = 1, int threads = 0);

/// The occupancy grid of the edited field: the model's, with every occupied cell inside an edit's
/// reach pushed forward through the edits (see the file comment). `left_box`, when given, counts
/// the occupied canonical cells the edits push (partly) out of the field's scene box: the
/// renderer edits samples in the box only, so that content is not drawn. With an outer region the
/// edits' outer cages must lie inside the scene box (InvalidInput otherwise).
OccupancyGrid edited_occupancy(const NerfModel& model, const FieldWarp& warp, std::size_t* left_box = nullptr);

}  // namespace sd
