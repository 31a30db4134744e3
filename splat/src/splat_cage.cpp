#include <sd/core/error.h>
#include <sd/splat/splat_cage.h>

#include <chrono>
#include <utility>

namespace sd {

SplatCage build_splat_cage(const Gaussians& g, const SplatCageOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  SplatProxyOptions po = o.proxy;
  po.core = true;
  SplatProxy sp = splat_proxy(g, po);
  const double proxy_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int vertices = o.cage.simplify.target_vertices;
  if (vertices > sp.surface.V.rows())
    throw InvalidInput(o.cage.name + ": " + std::to_string(vertices) + " cage vertices requested but the scene's proxy has only " +
                       std::to_string(sp.surface.V.rows()) + " (raise the proxy resolution)");
  BuildCageOptions bo = o.cage;
  if (bo.proxy == ProxyMode::Auto) bo.proxy = ProxyMode::Off;
  bo.tighten = bo.tighten && sp.core.F.rows() > 0;
  bo.guard = &sp.core;
  const std::size_t centres = static_cast<std::size_t>(sp.centres.rows());
  bo.enclose = std::move(sp.centres);  // up to N×3 doubles: moved, not copied
  SplatCage r;
  static_cast<BuiltCage&>(r) = build_cage(sp.surface, bo);
  r.splat_proxy = sp.stats;
  r.splat_proxy_seconds = proxy_seconds;
  r.centres_enclosed = centres;
  if (o.keep_proxy) r.splat_proxy_surface = std::move(sp.surface);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace sd
