#include <sd/core/error.h>
#include <sd/core/mesh/winding.h>
#include <sd/splat/splat_cage.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

namespace sd {

SplatCage build_splat_cage(const Gaussians& g, const SplatCageOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  SplatProxyOptions po = o.proxy;
  po.core = true;
  // Automatic closing (relative to the robust diagonal here): the rule of the mesh proxies.
  if (po.closing < 0) po.closing = auto_closing(o.cage.simplify.target_vertices);
  // The vertex budget of the surface the collapse simplifies: beyond it the surface is meshed on a
  // coarsened grid, still around the fine union the cage is tightened to.
  if (po.max_vertices < 0) po.max_vertices = auto_splat_budget(o.cage.simplify.target_vertices);
  SplatProxy sp = splat_proxy(g, po);
  const double proxy_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int vertices = o.cage.simplify.target_vertices;
  if (vertices > sp.surface.V.rows())
    throw InvalidInput(o.cage.name + ": " + std::to_string(vertices) +
                       " cage vertices requested but the scene's proxy has only " +
                       std::to_string(sp.surface.V.rows()) + " (raise the proxy resolution)");
  BuildCageOptions bo = o.cage;
  if (bo.proxy == ProxyMode::Auto) bo.proxy = ProxyMode::Off;
  // The paper's collapse order throughout unless asked (CageOptions::reach_tail).
  if (bo.simplify.reach_tail < 0) bo.simplify.reach_tail = 0;
  bo.tighten = bo.tighten && sp.core.F.rows() > 0;
  bo.guard = &sp.core;
  const std::size_t centres = static_cast<std::size_t>(sp.centres.rows());
  bo.enclose = std::move(sp.centres);  // up to N×3 doubles: moved, not copied
  SplatCage r;
  static_cast<BuiltCage&>(r) = build_cage(sp.surface, bo);
  r.splat_proxy = sp.stats;
  r.splat_proxy_seconds = proxy_seconds;
  r.centres_enclosed = centres;
  // What the cage leaves out: the selected centres outside (none when the guarantees hold) and
  // the left-out Gaussians outside, with their share of the scene's opacity mass.
  r.gaussians_outside = r.points_outside;
  double outside_mass = 0, total_mass = 0;
  for (Eigen::Index i = 0; i < g.size(); ++i) total_mass += sigmoid(g.opacity_logits(i));
  if (!sp.left_out.empty()) {
    Eigen::MatrixX3d q(static_cast<Eigen::Index>(sp.left_out.size()), 3);
    for (std::size_t k = 0; k < sp.left_out.size(); ++k)
      q.row(static_cast<Eigen::Index>(k)) = g.means.row(sp.left_out[k]).cast<double>();
    const Eigen::VectorXd w = winding_numbers(r.cage, q);
    for (std::size_t k = 0; k < sp.left_out.size(); ++k)
      if (w(static_cast<Eigen::Index>(k)) < 0.5) {
        ++r.gaussians_outside;
        outside_mass += sigmoid(g.opacity_logits(sp.left_out[k]));
      }
  }
  r.opacity_outside = total_mass > 0 ? outside_mass / total_mass : 0;
  if (o.keep_proxy) r.splat_proxy_surface = std::move(sp.surface);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace sd
