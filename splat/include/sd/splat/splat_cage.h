#pragma once
/// \file A cage for a 3DGS scene in one call (what `splatdeform --auto-cage N` and the demo use):
/// the scene's proxy surface (splat_proxy: the grown union of kσ ellipsoids), simplified to an
/// enveloping cage of N vertices by the seed method (simplify_envelope with push-out), then
/// tightened against the ungrown union. `cagebuild scene.ply` runs the same steps with every
/// option exposed and verification.
#include <sd/core/cage/simplify.h>
#include <sd/splat/splat_proxy.h>

#include <functional>

namespace sd {

struct SplatCageOptions {
  int vertices = 300;
  SplatProxyOptions proxy;
  bool tighten = true;
  std::function<void(std::size_t, std::size_t)> progress;  ///< collapse progress (done, total)
};

struct SplatCage {
  Mesh cage;
  SplatProxyStats proxy;
  CageStats simplify;
  std::size_t tighten_moves = 0;
  std::size_t centres_outside = 0;  ///< selected Gaussian centres outside the cage (winding < ½)
  double seconds = 0;
};

SplatCage build_splat_cage(const Gaussians& g, const SplatCageOptions& options = {});

}  // namespace sd
