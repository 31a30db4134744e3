#include <sd/core/cage/tighten.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/winding.h>
#include <sd/splat/splat_cage.h>

#include <chrono>

namespace sd {

SplatCage build_splat_cage(const Gaussians& g, const SplatCageOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  SplatProxyOptions po = o.proxy;
  po.core = true;
  SplatProxy sp = splat_proxy(g, po);
  if (o.vertices > sp.surface.V.rows())
    throw InvalidInput(std::to_string(o.vertices) + " cage vertices requested but the scene's proxy has only " +
                       std::to_string(sp.surface.V.rows()) + " (raise the proxy resolution)");
  SplatCage r;
  r.proxy = sp.stats;
  CageOptions co;
  co.target_vertices = o.vertices;
  co.push_out = true;
  co.progress = o.progress;
  r.cage = simplify_envelope(sp.surface, co, &r.simplify);
  if (o.tighten && sp.core.F.rows() > 0) {
    Eigen::Vector3d lo, hi;
    bounding_box(sp.core, lo, hi);
    r.tighten_moves = tighten_cage(r.cage, sp.core, 1e-3 * 0.5 * (hi - lo).norm());
  }
  const Eigen::VectorXd w = winding_numbers(r.cage, sp.centres);
  r.centres_outside = static_cast<std::size_t>((w.array() < 0.5).count());
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace sd
