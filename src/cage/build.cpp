#include <sd/core/cage/build.h>
#include <sd/core/cage/push_out.h>
#include <sd/core/cage/tighten.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/winding.h>

#include <chrono>
#include <utility>

namespace sd {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double half_diagonal(const Mesh& m) {
  Eigen::Vector3d lo, hi;
  bounding_box(m, lo, hi);
  return 0.5 * (hi - lo).norm();
}

// One attempt: the collapse of `input` or of its proxy, push-out, tightening.
BuiltCage build_once(const Mesh& input, const MeshReport& report, bool use_proxy, const BuildCageOptions& o) {
  BuiltCage r;
  const Mesh* surface = &input;
  Mesh proxy;
  if (use_proxy) {
    if (o.notify) o.notify(report.summary() + "; building an offset proxy");
    ProxyFigures pf;
    const auto tp = Clock::now();
    ProxyOptions po = o.proxy_options;
    if (po.closing < 0) po.closing = auto_closing(o.simplify.target_vertices);
    if (po.max_vertices < 0) po.max_vertices = auto_proxy_budget(o.simplify.target_vertices);
    OffsetProxy op = offset_proxy(input, po);
    proxy = std::move(op.surface);
    pf.stats = op.stats;
    pf.vertices = static_cast<std::size_t>(proxy.V.rows());
    pf.faces = static_cast<std::size_t>(proxy.F.rows());
    pf.seconds = since(tp);
    r.proxy = pf;
    if (static_cast<Eigen::Index>(o.simplify.target_vertices) > proxy.V.rows())
      throw InvalidInput(o.name + ": " + std::to_string(o.simplify.target_vertices) +
                         " vertices requested but the proxy has only " + std::to_string(proxy.V.rows()));
    surface = &proxy;
  }
  CageOptions co = o.simplify;
  // A cage simplified from a proxy may touch the proxy (which lies ε outside the input): it is
  // pushed off the input itself afterwards instead.
  co.push_out = o.push_out && !use_proxy;
  // The reach tail pulls the cage toward the surface it simplifies; from a proxy the distance that
  // decides is the input's to the cage (inner parts, gaps the closing filled), which it does not
  // see (cow, truck: no better, often worse), so automatic means off there.
  if (use_proxy && co.reach_tail < 0) co.reach_tail = 0;
  SimplifiedCage sc = simplify_envelope(*surface, co);
  r.cage = std::move(sc.cage);
  r.simplify = sc.stats;
  if (use_proxy && o.push_out)
    r.simplify.stuck_faces += push_out_meeting_faces(r.cage, input, 1e-3 * half_diagonal(input));
  if (o.tighten) {
    const Mesh& against = o.guard ? *o.guard : input;
    const auto tt = Clock::now();
    r.tighten_moves = tighten_cage(r.cage, against, 1e-3 * half_diagonal(against));
    r.tighten_seconds = since(tt);
  }
  if (use_proxy && o.keep_proxy) r.proxy_surface = std::move(proxy);
  return r;
}
}  // namespace

BuiltCage build_cage(const Mesh& input, const BuildCageOptions& o) {
  const auto t0 = Clock::now();
  if (input.F.rows() == 0) throw InvalidInput(o.name + ": no faces");
  const MeshReport report = check_mesh(input);
  const bool clean = report.is_closed_outward_manifold() && report.unreferenced_vertices == 0;
  const bool use_proxy = o.proxy == ProxyMode::On || (o.proxy == ProxyMode::Auto && !clean);
  if (!use_proxy && !clean)
    throw InvalidInput(o.name + ": " + report.summary() +
                       "; without a proxy the cage builder needs a closed, manifold, outward mesh");
  const Mesh& guard = o.guard ? *o.guard : input;

  BuiltCage r = build_once(input, report, use_proxy, o);
  std::optional<CageVerification> checked;  // verification of r.cage, when already done
  double checked_seconds = 0;
  if (o.proxy == ProxyMode::Auto && !use_proxy) {
    // A direct cage that breaks a guarantee (thin parts, contacts) is rebuilt from a proxy.
    const auto tv = Clock::now();
    CageVerification v = verify_cage(r.cage, guard);
    checked_seconds = since(tv);
    if (v.ok()) {
      checked = std::move(v);
    } else {
      const std::string failed = v.verdict();
      if (o.notify) o.notify("direct cage: " + failed + "; rebuilding from an offset proxy");
      r = build_once(input, report, true, o);
      r.direct_cage_failed = failed;
    }
  }
  if (o.measure) {
    const auto td = Clock::now();
    r.distances = surface_distances(input, r.cage, o.distance_samples);
    r.volume_ratio = mesh_volume(r.cage) / mesh_volume(input);
    r.distance_seconds = since(td);
  }
  if (o.verify) {
    if (checked) {
      r.verification = std::move(checked);
      r.verify_seconds = checked_seconds;
    } else {
      const auto tv = Clock::now();
      r.verification = verify_cage(r.cage, guard);
      r.verify_seconds = since(tv);
    }
  }
  if (o.enclose.rows() > 0) {
    const Eigen::VectorXd w = winding_numbers(r.cage, o.enclose);
    r.points_outside = static_cast<std::size_t>((w.array() < 0.5).count());
  }
  r.seconds = since(t0);
  return r;
}

}  // namespace sd
