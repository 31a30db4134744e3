#pragma once
/// \file Deforming one Gaussian scene through one rest cage for any number of target cages: the
/// stateful object beside the one-shot deform_gaussians (deform.h), as geometry-central pairs
/// HeatMethodDistanceSolver with heatMethodDistance. Construction checks the rest cage once and
/// prepares its coordinates (mean value or Green, coords/); bind() computes every Gaussian's
/// coordinates and their gradients once (a CageBinding, or reads a cache file); each deform()
/// is then one small matrix product per Gaussian plus the covariance and SH transport
/// (transport.h). Bindings larger than the memory limit are never held whole: deform() binds (or
/// reads) and applies them chunk by chunk.
///
///     CageDeformer d(cage, {.coords = Coords::Mvc});
///     d.bind(scene);
///     for (const Mesh& target : targets) { Gaussians g = scene; d.deform(target, g); ... }
#include <sd/core/mesh/mesh.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>
#include <sd/splat/silhouette.h>

#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace sd {
class CageBinding;

/// How a CageDeformer binds and deforms.
struct CageDeformerOptions {
  Coords coords = Coords::Mvc;
  Outside outside = Outside::Keep;
  BindingKind binding = BindingKind::Exact;
  GridBindingOptions grid;  ///< with BindingKind::Grid: resolution and tolerances
  /// Bytes a binding may hold at once; a larger one is bound and applied in chunks that fit.
  std::size_t memory_limit = std::size_t(4) << 30;
  /// A binding cache file: read when it exists (it must have been made for this scene, rest cage
  /// and coordinates, else InvalidInput), written when it does not.
  std::filesystem::path bind_cache;
  std::string cage_name = "cage";  ///< names the rest cage in messages
  /// Called with (Gaussians bound, total) now and then while binding, serialized; may be empty.
  std::function<void(std::size_t, std::size_t)> progress;
};

/// What bind() did.
struct BindStats {
  std::size_t gaussians = 0, basis = 0;  ///< bound points and basis elements (V, or V + F for Green)
  std::size_t bytes = 0;                 ///< of the whole binding
  bool chunked = false;                  ///< over the memory limit: bound per deform, chunk by chunk
  bool cache_read = false, cache_written = false;
  bool grid = false;            ///< a grid binding (BindingKind::Grid)
  GridBindingStats grid_stats;  ///< its nodes, shares and estimated errors
  double seconds = 0;
};

/// One rest cage, one bound scene, any number of targets (see the file comment).
class CageDeformer {
 public:
  /// Checks `rest_cage` (closed, manifold, outward; InvalidInput naming options.cage_name) and
  /// prepares its coordinates. Green coordinates with Outside::Deform are refused (defined inside
  /// the cage only).
  explicit CageDeformer(const Mesh& rest_cage, const CageDeformerOptions& options = {});
  ~CageDeformer();
  CageDeformer(CageDeformer&&) noexcept;
  CageDeformer& operator=(CageDeformer&&) noexcept;

  const Mesh& rest_cage() const;
  const CageDeformerOptions& options() const;

  /// Throws InvalidInput unless `target` has the rest cage's vertex count and faces and finite
  /// coordinates (naming `target_name`). deform() calls it; call it early to fail before work.
  void check_target(const Mesh& target, const std::string& target_name = "target") const;

  /// Binds the centres of `g` (its rest state) once. Reads the cache file when one is set and
  /// exists, writes it when it does not (for chunked scenes: during the first deform()). A grid
  /// binding (BindingKind::Grid) is held whole; its cache file (GridBinding::save) also records the
  /// grid options, and one made with others is refused.
  const BindStats& bind(const Gaussians& g);
  /// Binds `g` (its rest state) with coordinates computed elsewhere instead — e.g.
  /// NestedCageMap::bind, a nested edit's map, linear in its inner cage's vertices, so the
  /// deformer's rest cage is that inner cage. `binding` must cover g's centres over a basis of
  /// the rest cage's vertices (a mean value deformer; InvalidInput otherwise). No cache file is
  /// read or written; deform() and the gradients then use it as their own.
  const BindStats& adopt(const Gaussians& g, CageBinding binding);
  bool bound() const;
  const BindStats& bind_stats() const;
  /// The binding held in memory (null before bind() and for a chunked binding).
  const CageBinding* binding() const;

  /// Deforms `g` — the bound scene, at rest (InvalidInput otherwise) — in place for `target`,
  /// with Outside handling (kept, deformed or dropped). Returns this call's figures. A grid binding
  /// keeps its node displacements from the previous target and applies only the basis rows that
  /// changed (a drag of a few vertices: nodes × moved vertices instead of × all; the same result
  /// to rounding, DeformStats::incremental); the exact binding recomputes every product.
  DeformStats deform(const Mesh& target, Gaussians& g, const std::string& target_name = "target");
  /// The same into `out`: `rest` (the bound scene at rest) is left as it is and `out` becomes it
  /// deformed, its arrays reused when they have the size already (a live editor's loop).
  DeformStats deform(const Mesh& target, const Gaussians& rest, Gaussians& out,
                     const std::string& target_name = "target");
  /// A drag: the previous target (of deform or update) with vertices `moved` at `positions`
  /// (one row each), `rest` deformed into `out`; the same as deform() of that target. InvalidInput
  /// before any deform, for an index out of range or a non-finite position.
  DeformStats update(const std::vector<int>& moved, const Eigen::MatrixX3d& positions, const Gaussians& rest,
                     Gaussians& out);
  /// The target of the previous deform or update (InvalidInput before any).
  const Mesh& last_target() const;
  /// The same, with J_i Σ_i (rest Σ_i) of every Gaussian the cage moves into `js`, Σ_i for the
  /// others, for vertex_jacobian: jacobian_times_covariance's products from the same pass over
  /// the binding (one read of it instead of two). Same conditions as vertex_gradient.
  DeformStats deform(const Mesh& target, Gaussians& g, std::vector<Eigen::Matrix3d>& js);

  /// The chain rule through deform(): given ∂L/∂(means, covariances) of the scene deformed to
  /// `target` (e.g. SilhouetteRasterizer::backward on it), ∂L/∂(target's vertices), V×3, from
  /// μ' = x + Σ_j c_j(x) δ_j and Σ' = J Σ Jᵀ with J = I + Σ_j δ_j ∇c_j(x)ᵀ:
  ///   ∂L/∂δ_j = Σ_i c_j(x_i) ∂L/∂μ'_i + 2 G_i J_i Σ_i ∇c_j(x_i),   G_i = ∂L/∂Σ'_i (symmetric).
  /// `rest` is the bound scene at rest. Mean value coordinates, the binding held in memory, and
  /// Outside keep or deform only (InvalidInput otherwise). The same sums on any number of threads.
  Eigen::MatrixX3d vertex_gradient(const Gaussians& rest, const Mesh& target, const SilhouetteGradients& grads) const;

  /// The Jacobian of α at the pixels of `pj` — SilhouetteRasterizer::pixel_jacobians on
  /// `deformed`, the bound scene `rest` deformed to `target`, seen by `cam` with `options` — with
  /// respect to the target's vertices: one row per request, column 3j + axis for vertex j (the
  /// same chain as vertex_gradient, row by row). Same conditions as vertex_gradient.
  Eigen::MatrixXd vertex_jacobian(const Gaussians& rest, const Mesh& target, const Gaussians& deformed,
                                  const Camera& cam, const RasterOptions& options, const PixelJacobians& pj) const;
  /// The same with J_i Σ_i of every Gaussian given (jacobian_times_covariance for this target, or
  /// deform's), for many views of one deformed scene: the products are then computed once, not
  /// per view.
  Eigen::MatrixXd vertex_jacobian(const Gaussians& rest, const Mesh& target, const Gaussians& deformed,
                                  const Camera& cam, const RasterOptions& options, const PixelJacobians& pj,
                                  const std::vector<Eigen::Matrix3d>& js) const;
  /// J_i Σ_i for every bound Gaussian i (J the binding's Jacobian for `target`, Σ the rest
  /// covariance), in parallel. Same conditions as vertex_gradient.
  std::vector<Eigen::Matrix3d> jacobian_times_covariance(const Gaussians& rest, const Mesh& target) const;

  /// Writes the binding held in memory to a cache file (atomically). InvalidInput when nothing is
  /// bound or the binding is chunked.
  void save(const std::filesystem::path& path) const;

 private:
  void check_gradient_use(const char* what) const;
  DeformStats deform_impl(const Mesh& target, const Gaussians* from, Gaussians& g, const std::string& target_name,
                          std::vector<Eigen::Matrix3d>* js);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sd
