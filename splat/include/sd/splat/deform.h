#pragma once
/// \file Deforming a Gaussian scene through a cage (mean value coordinates, [gaussian-transport]): each
/// centre moves by the cage map f(x) = Σ w_i(x) v'_i and its covariance by the local Jacobian J of
/// f through transport_gaussian (J Σ Jᵀ, SH rotated). J is either
///  - exact: Σ v'_i ∇w_iᵀ from the analytic weight gradients, stored in a CageBinding so any
///    number of target cages cost one matrix product each (the default), or
///  - sampled: central differences along the Gaussian's own axes at `axis_step` standard
///    deviations (the fit spans the Gaussian, as CAGE-GS/GSDeformer do); streaming, 7 weight
///    evaluations per Gaussian, nothing kept.
/// Both are exact for affine cage edits.
#include <sd/core/coords/grid_binding.h>
#include <sd/core/coords/kind.h>
#include <sd/core/coords/lattice.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/gaussians.h>

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>

namespace sd {

/// What happens to Gaussians outside the rest cage.
enum class Outside {
  Keep,    ///< Gaussians outside the rest cage stay as they are (what partial cages need)
  Deform,  ///< move them too (mean value coordinates extrapolate)
  Drop,    ///< remove them
};

/// How the Jacobian of the cage map at each Gaussian is obtained (see the file comment).
enum class JacobianMode { Exact, Sampled };

// Coords (coords/kind.h): mean value or Green coordinates; Green with Outside::Deform is refused
// (defined inside the cage only).

/// Options of deform_gaussians.
/// How a binding stores the scene's coordinates (exact Jacobian).
enum class BindingKind {
  Exact,  ///< every Gaussian's coordinates and gradients (CageBinding)
  Grid,   ///< on a grid where the map is smooth, exact per Gaussian elsewhere (GridBinding)
};

struct DeformOptions {
  Outside outside = Outside::Keep;
  JacobianMode jacobian = JacobianMode::Exact;
  Coords coords = Coords::Mvc;
  double axis_step = 0.5;  ///< sampled Jacobian: offset in standard deviations along each axis
  /// Exact Jacobian: bytes the binding may hold at once; larger scenes are bound and deformed in
  /// chunks of points that fit (same result, nothing kept between chunks but the cache file).
  std::size_t memory_limit = std::size_t(4) << 30;
  /// Exact Jacobian: a binding cache file. Read when it exists (it must have been made for this
  /// scene and rest cage, else InvalidInput), written when it does not.
  std::filesystem::path bind_cache;
  /// Exact Jacobian: the binding's kind, and a grid binding's resolution and tolerances.
  BindingKind binding = BindingKind::Exact;
  GridBindingOptions grid;
  /// Called with (Gaussians bound or deformed, total) now and then, serialized; may be empty.
  std::function<void(std::size_t, std::size_t)> progress;
  std::string cage_name = "cage", target_name = "target";  ///< name the cages in messages
};

/// What a deformation did: counts, det J range, displacements, binding figures, timings.
struct DeformStats {
  std::size_t gaussians = 0, inside = 0, outside_kept = 0, outside_deformed = 0, dropped = 0;
  std::size_t moved = 0;                               ///< Gaussians moved (inside, or all with Outside::Deform)
  std::size_t inverted = 0;                            ///< of those, where det J ≤ 0
  double det_min = 0, det_max = 0;                     ///< range of det J over the moved Gaussians (volume change)
  double displacement_max = 0, displacement_mean = 0;  ///< of the moved centres
  double seconds = 0;                                  ///< everything (for CageDeformer::deform: that call)
  double bind_seconds = 0;                             ///< computing coordinates (or reading the cache)
  std::size_t chunks = 0, binding_bytes = 0;           ///< exact Jacobian: chunks used, bytes of the whole binding
  bool grid = false;                                   ///< a grid binding was used
  GridBindingStats grid_stats;                         ///< its nodes, shares and estimated errors
  /// Grid binding: basis rows (vertices; faces too for Green) whose displacement changed since
  /// this deformer's previous target, and whether only those were applied (a drag).
  std::size_t rows_changed = 0;
  bool incremental = false;
  bool cache_read = false, cache_written = false;
};

/// A map of Gaussian centres for transport_gaussians: `map(i, x, y, J)` for Gaussian i at x returns
/// whether i lies in the map's domain (inside the rest cage or the lattice's box, moved by an edit)
/// and sets y = f(x) and J = ∂f/∂x there. Outside it returns false, and sets y and J then too
/// when the transport deforms outside Gaussians (Outside::Deform).
using CentreMap = std::function<bool(Eigen::Index i, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& J)>;
/// The same for many centres at once (a map that vectorizes across them, e.g. the grid binding):
/// for Gaussians idx[k] at x[k], k < n, sets inside[k] (1 in the domain, else 0) and y[k], J[k]
/// where a CentreMap would.
using BatchCentreMap = std::function<void(const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* x,
                                          Eigen::Vector3d* y, Eigen::Matrix3d* J, char* inside)>;

/// Options of transport_gaussians.
struct TransportOptions {
  Outside outside = Outside::Keep;  ///< what happens to Gaussians outside the map's domain
  std::size_t grain = 1024;         ///< Gaussians per task
  /// Called with (Gaussians done, total) now and then, serialized; may be empty.
  std::function<void(std::size_t, std::size_t)> progress;
};

/// The Gaussian transport loop that every deformation runs (cage bindings, sampled Jacobians,
/// lattices, edit files): each Gaussian's centre is mapped; inside the domain (or everywhere with
/// Outside::Deform) it moves by transport_gaussian (J Σ Jᵀ, SH rotated), outside it is kept as it
/// is, to the bit, or removed (Outside::Drop). Returns the figures: counts, det J range and
/// inverted count over the moved Gaussians, their displacements (seconds left 0).
/// `map_for_task()` is called once per task of `grain` Gaussians and returns the map that task
/// uses, so a map can keep scratch buffers per task; a map without any returns the same callable.
DeformStats transport_gaussians(Gaussians& g, const std::function<CentreMap()>& map_for_task,
                                const TransportOptions& options = {});
/// The same loop with a batch map (called for up to 32 consecutive Gaussians at a time).
DeformStats transport_gaussians(Gaussians& g, const std::function<BatchCentreMap()>& map_for_task,
                                const TransportOptions& options = {});

/// Deforms `g` in place through the cage `cage` → `target` and returns the figures. With the exact
/// Jacobian this is CageDeformer (cage_deformer.h) used once: bind (or read options.bind_cache)
/// chunk by chunk and apply; with the sampled one it streams. Inside/outside by the rest cage.
/// Throws InvalidInput (naming options.cage_name / target_name) for a cage that is not closed,
/// manifold and outward, a target without the cage's vertices and faces, Green coordinates with
/// Outside::Deform, a non-positive axis step or a binding cache made for anything else.
DeformStats deform_gaussians(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& options = {});

/// A lattice over the scene's robust bounds: the [1 %, 99 %] quantiles of the means per axis,
/// grown by `margin` of their extent on each side, with `n` nodes per axis.
Lattice robust_lattice(const Gaussians& g, const Eigen::Vector3i& n, double margin = 0.05);

/// Deforms `g` in place by the lattice map rest → `nodes` (lattice.h): centres by f, covariances
/// by J Σ Jᵀ with J the exact Jacobian, SH bands rotated by polar(J) (transport_gaussian).
/// Gaussians outside the box are kept (counted in outside_kept). Nodes equal to the rest nodes
/// leave the scene unchanged to the bit. Throws InvalidInput for a bad lattice or node count.
DeformStats deform_gaussians_lattice(Gaussians& g, const Lattice& lattice, const Eigen::MatrixX3d& nodes,
                                     LatticeBasis basis,
                                     const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace sd
