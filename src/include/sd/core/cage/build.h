#pragma once
/// \file The whole cage-building pipeline in one call (what `cagebuild`, `build_splat_cage` and
/// `cagebench` run): an optional offset proxy of messy input, the seed paper's enveloping edge
/// collapse (simplify.h, [seed-cage] §3.1), push-out of faces touching the input (§3.1.4),
/// the tightening pass (tighten.h), and optionally exact verification (verify.h), enclosure of
/// extra points (winding numbers) and Metro-like distances (mesh/distances.h).
///
/// Where data enters and leaves: `input` is what the cage must envelop; when `guard` is set, the
/// surface the cage must not cut is that one instead (a 3DGS scene: the cage is simplified from
/// the grown ellipsoid union and must not cut the ungrown one). Nothing is printed; `notify`
/// receives one line per notable event (a proxy being built, the direct cage being rebuilt).
#include <sd/core/cage/proxy.h>
#include <sd/core/cage/simplify.h>
#include <sd/core/cage/verify.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <functional>
#include <optional>
#include <string>

namespace sd {

/// When build_cage simplifies an offset proxy instead of the input.
enum class ProxyMode {
  Auto,  ///< a proxy when the input is not a closed, manifold, outward mesh without loose vertices;
         ///< a direct cage that breaks a guarantee is also rebuilt from a proxy
  On,    ///< always simplify an offset proxy
  Off,   ///< never (the input must then be clean; InvalidInput otherwise)
};

/// Options of build_cage.
struct BuildCageOptions {
  /// The collapse: target vertex count, tolerance, S_c/S_n, placement, progress. Its `push_out`
  /// is set by build_cage (on the input directly, after the collapse when a proxy is simplified).
  CageOptions simplify;
  ProxyMode proxy = ProxyMode::Auto;
  ProxyOptions proxy_options;
  bool push_out = true;  ///< push faces off the input ([seed-cage] §3.1.4); false keeps them where they are
  bool tighten = true;   ///< the tightening pass (tighten.h)
  /// The surface the cage must not cut, for tightening and verification (not owned; default:
  /// `input` itself).
  const Mesh* guard = nullptr;
  bool verify = false;   ///< exact verification (BuiltCage::verification)
  bool measure = false;  ///< Metro-like distances to `input` and the volume ratio
  std::size_t distance_samples = 100000;
  /// Points that must end up inside the cage (e.g. Gaussian centres, N×3); counted when given.
  Eigen::MatrixX3d enclose;
  bool keep_proxy = false;     ///< return the proxy surface that was simplified (BuiltCage::proxy_surface)
  std::string name = "input";  ///< names the input in messages
  std::function<void(const std::string&)> notify;  ///< one-line event messages; may be empty
};

/// Figures of the proxy step, when one was built.
struct ProxyFigures {
  ProxyStats stats;
  std::size_t vertices = 0, faces = 0;
  double seconds = 0;
};

/// The cage and every figure of its construction and checks.
struct BuiltCage {
  Mesh cage;                          ///< closed, manifold, outward
  CageStats simplify;                 ///< its stuck_faces include the push-out after a proxy
  std::optional<ProxyFigures> proxy;  ///< set when the cage was simplified from a proxy
  Mesh proxy_surface;                 ///< with keep_proxy: the proxy that was simplified
  /// Set when a direct cage (ProxyMode::Auto on clean input) broke a guarantee and the cage was
  /// rebuilt from a proxy: what failed.
  std::string direct_cage_failed;
  std::size_t tighten_moves = 0;
  double tighten_seconds = 0;
  std::optional<CageVerification> verification;  ///< with verify (against the guard)
  double verify_seconds = 0;
  std::size_t points_outside = 0;             ///< rows of `enclose` with winding number < ½
  std::optional<SurfaceDistances> distances;  ///< with measure: input ↔ cage
  double volume_ratio = 0;                    ///< with measure: cage volume / input volume
  double distance_seconds = 0;
  double seconds = 0;  ///< the whole call
  /// Verification passed and every `enclose` point is inside.
  bool ok() const { return verification && verification->ok() && points_outside == 0; }
};

/// Builds an enveloping cage of `input` (a mesh with faces) as described above. Throws
/// InvalidInput naming `options.name` for input without faces, unclean input with ProxyMode::Off,
/// or a proxy with fewer vertices than requested.
BuiltCage build_cage(const Mesh& input, const BuildCageOptions& options);

}  // namespace sd
