#pragma once
/// \file Meshing implicit functions (marching tetrahedra over sampled grids).
#include <sd/core/mesh/mesh.h>

#include <functional>
#include <vector>

namespace sd {

/// Scalar field f(p): negative inside, positive outside.
using ScalarField = std::function<double(const Eigen::Vector3d&)>;

/// Zero level set of `f` over the box [lo, hi] sampled on a grid of spacing `step`, by marching
/// tetrahedra (each cube split into 6 tetrahedra around its main diagonal, the same split in every
/// cube, so faces match between neighbours). If f > 0 on the whole box boundary the result is a
/// closed, 2-manifold, outward-oriented triangle mesh; vertices are shared between faces.
/// `f` should be a signed distance or close to one: grid values within 0.05·step of zero are moved
/// to ±0.05·step, which keeps every output vertex at least about 5 % of a step away from grid
/// vertices (no sliver triangles, no coincident vertices) at the price of moving the surface by
/// at most that much there.
/// `f` is evaluated from several threads at once and must be thread-safe.
/// Throws InvalidInput for an empty box, a non-positive step or more than 2^31 grid points.
Mesh mesh_implicit(const ScalarField& f, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step);

/// A scalar field sampled on a regular grid: value (i, j, k) at lo + step·(i, j, k).
struct GridSamples {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  double step = 1;
  long nx = 0, ny = 0, nz = 0;
  std::vector<double> values;  ///< x fastest, then y, then z
  std::size_t index(long i, long j, long k) const { return static_cast<std::size_t>((k * ny + j) * nx + i); }
  Eigen::Vector3d position(long i, long j, long k) const {
    return lo + step * Eigen::Vector3d(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k));
  }
};

/// A grid over [lo, hi] (at least; the far corner is rounded up to whole steps) filled with
/// `fill`, for callers that scatter values themselves. Throws like mesh_implicit.
GridSamples empty_grid(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step, double fill);

/// `f` at every grid point (in parallel).
GridSamples sample_grid(const ScalarField& f, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step);

/// Euclidean distance from every grid point to the nearest grid point where `inside` holds
/// (infinity when there is none), exact on the grid (separable lower-envelope transform,
/// Felzenszwalb–Huttenlocher [edt]); `inside` has one flag per grid point, in values' order.
std::vector<double> distance_transform(const GridSamples& grid, const std::vector<char>& inside);

/// Morphological closing of the set {values < level} by a ball of `radius` (dilate, then erode),
/// in place: afterwards {values < level} is the old set plus what the closing adds (gaps, tunnels
/// and hollows narrower than about 2·radius filled); values outside change to stay a distance-like
/// field for the mesher. The grid must leave `radius` of room around the set (the erosion treats
/// points beyond the grid as outside). Returns the number of grid points added.
std::size_t close_grid(GridSamples& grid, double level, double radius);

/// A conservative coarsening of `fine` by an integer `factor` >= 1: the coarse grid has factor ×
/// its step, its points at every factor-th fine point (from the fine origin, one coarse step
/// beyond the fine grid on every side), and each holds the minimum of the fine values over the
/// coarse cubes around it (±factor fine steps per axis; the fine grid's largest value where
/// the window leaves it).
/// Every coarse cube then lies in one fine block whose samples are all at least its corners', so
/// the coarse piecewise-linear field is nowhere above the fine one: for any level, the coarse
/// level set encloses the fine one (what mesh_grid meshes), with about factor² fewer triangles.
GridSamples coarsen_grid(const GridSamples& fine, int factor);

/// The number of vertices mesh_grid(grid, offset) would have (one per grid edge of the
/// triangulation whose ends lie on different sides of the level), counted without meshing.
std::size_t count_grid_vertices(const GridSamples& grid, double offset = 0);

/// The level set values = `offset` of a sampled grid, with mesh_implicit's triangulation, snapping
/// and guarantees (closed and outward when the values exceed `offset` on the grid boundary).
Mesh mesh_grid(const GridSamples& grid, double offset = 0);

}  // namespace sd
