#pragma once
/// \file A cage binding whose coordinates live on a grid: the warp-grid binding.
///
/// A CageBinding stores every point's coordinates and gradients (16 bytes per point and basis
/// element). The cage map is smooth away from the cage, so here the nodes of a sparse grid over
/// the points' box carry the exact coordinates c_j (values only, 4 bytes per node and element,
/// stored basis-major so a drag reads only the moved elements' columns) and a point takes its
/// displacement from the **cubic B-spline quasi-interpolant** of the node displacements
/// d_n = Σ_j c_j(n) Δ_j: coefficients (−d_{i−1} + 8 d_i − d_{i+1})/6 along each axis (exact for
/// cubic polynomials, error O(h⁴)), the Jacobian J = I + ∂d/∂x the spline's derivative (continuous
/// across cells, error O(h³)). `gridbench` measured it against trilinear interpolation of node
/// displacements and node Jacobians: one to two orders of magnitude more accurate at a quarter of
/// the memory per node (docs/benchmarks.md).
///
/// A cell interpolates only where the map is smooth enough: its 6³ support nodes (the spline's
/// 4³ and the prefilter's ring) and its centre lie inside the rest cage, and at its centre the
/// interpolated map of three probe deformations — 30° twists about the box's three axes, smooth
/// and large like real edits — is within the tolerances of the exact one (positions relative to
/// the cage diagonal, Jacobians relative in the Frobenius norm). Points in other cells (crossed by
/// the cage surface, outside it, or failing the estimate) keep exact per-point coordinates, as a
/// CageBinding. The probe errors are an estimate at one point per cell, not a bound; the stats
/// give their maximum over the interpolated cells. A grid that would need more nodes than
/// max_node_share of the points (a small scene) is not built: every point is then bound exactly
/// (stats.nodes = 0).
///
/// Per target: prepare() (nodes × basis, then the prefilter, the coefficients packed in rows along
/// x that neighbouring cells share, and the exactly bound points' sums) or update() from the
/// previous target (the same through the changed basis rows only); map() or
/// map_batch() (batches of points through one kernel, the same bits) per point. save() and
/// load() keep it in a cache file.
#include <sd/core/coords/binding.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

namespace sd {

/// Uniform cubic B-spline weights of nodes i−1 … i+2 at t ∈ [0, 1] and their t-derivatives.
void cubic_bspline_weights(double t, double w[4], double dw[4]);

struct GridBindingOptions {
  int cells = 192;                   ///< cells along the longest side of the points' box (see splatdeform.md)
  double position_tolerance = 1e-5;  ///< of the cage diagonal, for the probe twists at a cell centre
  double jacobian_tolerance = 1e-4;  ///< relative, Frobenius, for the same
  double max_node_share = 0.5;       ///< more nodes than this share of the points: bind every point exactly
  /// ... unless that exact binding would take more bytes than this: then nothing is bound
  /// (stats.declined) and the caller binds exactly its own way (CageDeformer: in chunks).
  std::size_t exact_memory_limit = SIZE_MAX;
};

struct GridBindingStats {
  std::size_t nodes = 0, cells = 0, cells_interpolated = 0;
  std::size_t coefficients = 0;  ///< the spline's coefficient nodes
  std::size_t points_interpolated = 0, points_exact = 0;
  double cell_size = 0;           ///< h
  double max_position_error = 0;  ///< of the diagonal: the probes' worst over interpolated cells
  double max_jacobian_error = 0;  ///< relative: the same
  std::size_t bytes = 0;          ///< nodes' coordinates, tables and the exact points' binding
  double seconds = 0;
  bool declined = false;  ///< no grid and an exact binding over exact_memory_limit: nothing bound
};

class GridBinding {
 public:
  static constexpr std::uint32_t kCacheVersion = 1;  ///< of the cache file (save, load)

  /// c_j(x) into w[0, basis) (no gradients); returns 1 inside the rest cage, 0 outside, ½ on it.
  using Values = std::function<double(const Eigen::Vector3d& x, double* w)>;
  /// The exact per-point binding of a subset of points (e.g. CageBinding::bind(mvc, points)).
  using Exact = std::function<CageBinding(const Eigen::Ref<const Eigen::MatrixX3d>& points)>;

  /// Binds the rows of `points` to a cage with `basis` elements whose rest vertices are `cage`
  /// (the probes move them; for Green coordinates pass `probe_basis` to turn a moved cage into the
  /// basis displacement, else the displacement is the vertex move). Values/Exact are called from
  /// several threads at once.
  static GridBinding bind(const Eigen::MatrixX3d& cage_vertices, std::size_t basis,
                          const Eigen::Ref<const Eigen::MatrixX3d>& points, const Values& values, const Exact& exact,
                          const std::function<Eigen::MatrixX3d(const Eigen::MatrixX3d& moved)>& probe_basis,
                          const GridBindingOptions& options = {});

  /// Writes the binding to a cache file (atomically), tagged with `key` (its scene, rest cage and
  /// coordinates) and the options it was made with.
  void save(const std::filesystem::path& path, const BindingKey& key, const GridBindingOptions& options) const;
  /// Reads a cache file written by save. InvalidInput naming the file when it is not one, is
  /// corrupt (sizes, CRC-32 per 4 MiB block and of the header, every index), of another version,
  /// or was made for another key (fingerprints compared where non-zero) or other options.
  static GridBinding load(const std::filesystem::path& path, const BindingKey& expect,
                          const GridBindingOptions& options);

  Eigen::Index points() const { return static_cast<Eigen::Index>(slot_.size()); }
  Eigen::Index basis() const { return basis_; }
  const GridBindingStats& stats() const { return stats_; }
  /// 1 inside the rest cage at point i, 0 outside, ½ on it (interpolated points are inside).
  float inside(Eigen::Index i) const;

  /// The per-deformation state: the B-spline coefficients of the node displacements for one
  /// basis displacement (#basis×3, target − rest). Computed once per target (nodes × basis).
  struct Prepared {
    std::vector<double> d;      ///< the node displacements, 3 per node
    std::vector<double> coef;   ///< the spline's coefficients, 3 per coefficient node
    std::vector<float> packed;  ///< the coefficients in rows along x (4 floats each), shared by the cells
    std::vector<double> exact;  ///< each exactly bound point's displacement (3) and Jacobian less I (9)
    bool incremental = false;   ///< the last update applied only the changed rows (or none changed)
    Eigen::MatrixX3d delta;
  };
  Prepared prepare(const Eigen::MatrixX3d& delta) const;
  /// The same into `p`, reusing its buffers.
  void prepare_into(Prepared& p, const Eigen::MatrixX3d& delta) const;
  /// Moves `p` to the displacement `delta` through the basis rows that changed only (a drag: the
  /// map is linear in them, nodes × changed rows instead of × all), then the prefilter; the same
  /// as prepare(delta) to rounding. Returns the number of rows that changed.
  std::size_t update(Prepared& p, const Eigen::MatrixX3d& delta) const;

  /// Starts loading the cell blocks of points [first, first + count) into the cache (a caller
  /// going through the points in order calls it a batch ahead: a scene's points are seldom in
  /// cell order, so each point's block comes from anywhere in the grid).
  void prefetch(const Prepared& p, Eigen::Index first, std::size_t count) const;
  /// x' (given the rest position x) and, when J is not null, the Jacobian at point i.
  void map(const Prepared& p, Eigen::Index i, const Eigen::Vector3d& x, Eigen::Vector3d& out, Eigen::Matrix3d* J) const;
  /// The same for points idx[0, n) at x[k] into out[k], J[k] (J not null), the interpolated ones
  /// in batches through the kernel of the widest instruction set (the same bits as map).
  void map_batch(const Prepared& p, const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* x,
                 Eigen::Vector3d* out, Eigen::Matrix3d* J) const;

 private:
  void interpolate(const float* packed, std::int32_t cell, const Eigen::Vector3d& x, Eigen::Vector3d& d,
                   Eigen::Matrix3d* J) const;
  void exact_point(const Prepared& p, Eigen::Index e, const Eigen::Vector3d& x, Eigen::Vector3d& out,
                   Eigen::Matrix3d* J) const;
  void cell_position(std::int32_t cell, const Eigen::Vector3d& x, float t[3]) const;
  void prefilter(Prepared& p) const;
  void add_exact(Prepared& p, const std::vector<Eigen::Index>& rows, const Eigen::MatrixX3d& delta) const;
  void pack(Prepared& p) const;
  Eigen::Vector3d lo_;
  double h_ = 1;
  Eigen::Index basis_ = 0;
  std::size_t nodes_ = 0;
  FloatArray values_;                        // basis × node (column j contiguous): c_j at the nodes
  std::vector<std::int32_t> coef_taps_;      // per coefficient node: its 27 value nodes
  std::vector<std::int32_t> cell_coef_;      // per interpolated cell: its 64 coefficient nodes
  std::vector<std::int32_t> row_at_;         // per interpolated cell: its 16 rows' offsets in Prepared::packed
  std::vector<std::int32_t> run_coef_;       // per node of the packed rows: its coefficient
  bool build_rows();                         // row_at_, run_coef_ from cell_at_, cell_coef_ (false: they disagree)
  std::vector<std::array<int, 3>> cell_at_;  // per interpolated cell: its grid position
  std::vector<std::int32_t> slot_;           // per point: ≥ 0 interpolated cell, < 0: −1 − exact index
  CageBinding exact_;                        // the exact points
  GridBindingStats stats_;
};

}  // namespace sd
