#pragma once
/// \file Deforming a Gaussian scene through a cage (mean value coordinates, REFERENCE §6): each
/// centre moves by the cage map f(x) = Σ w_i(x) v'_i; its covariance by the local Jacobian of f,
/// sampled by central differences along the Gaussian's own axes (offsets of `axis_step` standard
/// deviations, so the fit spans the Gaussian itself, as CAGE-GS/GSDeformer do) and applied with
/// transport_gaussian (J Σ Jᵀ, SH rotated). Exact for affine cage edits. Streaming: weights are
/// computed per Gaussian and not kept (binding caches are a later step).
#include <sd/core/mesh.h>
#include <sd/splat/gaussians.h>

#include <cstddef>
#include <string>

namespace sd {

enum class Outside {
  Keep,    ///< Gaussians outside the rest cage stay as they are (what partial cages need)
  Deform,  ///< move them too (mean value coordinates extrapolate)
  Drop,    ///< remove them
};

struct DeformOptions {
  Outside outside = Outside::Keep;
  double axis_step = 0.5;  ///< Jacobian sampling offset, in standard deviations along each axis
};

struct DeformStats {
  std::size_t gaussians = 0, inside = 0, outside_kept = 0, outside_deformed = 0, dropped = 0;
  std::size_t inverted = 0;  ///< Gaussians where det J ≤ 0
  double seconds = 0;
};

/// Checks the rest cage (closed, manifold, outward) and that `target` has its topology: the same
/// vertex count and the same faces. Throws InvalidInput naming `cage_name`/`target_name`.
void check_cage_pair(const Mesh& cage, const Mesh& target, const std::string& cage_name = "cage",
                     const std::string& target_name = "target");

/// Deforms `g` in place. Inside/outside by the generalized winding number of the rest cage.
void deform_gaussians(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& options = {},
                      DeformStats* stats = nullptr);

}  // namespace sd
