#include <sd/core/cage/verify.h>
#include <sd/core/coords/check.h>
#include <sd/core/error.h>

#include <Eigen/LU>
#include <cmath>
#include <string>
#include <vector>

#include "nested_impl.h"

namespace sd {

namespace {

// The outer cage with the inner one (vertices `inner_V`) inside it, faces flipped: a closed
// surface with two components bounding the shell.
Mesh shell_cage(const Mesh& outer, const Mesh& inner, const Eigen::MatrixX3d& inner_V) {
  Mesh s;
  s.V.resize(outer.V.rows() + inner_V.rows(), 3);
  s.V << outer.V, inner_V;
  s.F.resize(outer.F.rows() + inner.F.rows(), 3);
  s.F.topRows(outer.F.rows()) = outer.F;
  for (Eigen::Index f = 0; f < inner.F.rows(); ++f) {
    const int o = static_cast<int>(outer.V.rows());
    s.F.row(outer.F.rows() + f) << inner.F(f, 0) + o, inner.F(f, 2) + o, inner.F(f, 1) + o;
  }
  return s;
}

}  // namespace

NestedCageMap::NestedCageMap(const Mesh& inner, const Eigen::MatrixX3d& inner_target, const Mesh& outer,
                             const NestedCageOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.o = options;
  const std::string& n = options.name;
  if (!(options.tolerance > 0) || options.max_iterations < 0)
    throw InvalidInput(n + ": the Newton tolerance must be positive");
  check_cage(inner, n + ".inner");
  check_cage(outer, n + ".outer");
  Mesh target = inner;
  target.V = inner_target;
  check_cage_target(inner, target, n + ".inner", n + ".target");
  check_cage(target, n + ".target");
  m.outer = std::make_unique<nested_detail::CagePiece>(outer, outer.V, Coords::Mvc, n + ".outer");
  // The outer cage strictly contains the inner one (and, continuous, the edited one): every
  // vertex inside and no faces crossing (the shell cage is then a simple closed surface).
  auto check_inside = [&](const Eigen::MatrixX3d& V, const std::string& where, const std::string& what,
                          const std::string& hint) {
    int out = 0;
    for (Eigen::Index i = 0; i < V.rows(); ++i) out += !m.outer->inside(V.row(i).transpose());
    if (out)
      throw InvalidInput(where + ": outer cage does not strictly contain the " + what + " (" + std::to_string(out) +
                         " of its " + std::to_string(V.rows()) + " vertices outside)" + hint);
    const Mesh s = shell_cage(outer, inner, V);
    if (const auto p = first_self_intersection(s))
      throw InvalidInput(where + ": outer cage does not strictly contain the " + what +
                         " (outer and inner faces cross)" + hint);
    return s;
  };
  const Mesh shell_rest = check_inside(inner.V, n + ".outer", "inner cage", "");
  m.inner = std::make_unique<nested_detail::CagePiece>(inner, inner_target, options.coords, n + ".inner");
  m.inner_seed = std::make_unique<nested_detail::CagePiece>(target, inner.V, options.coords, n + ".target");
  if (options.mode == NestedMode::Continuous) {
    const Mesh shell_edit =
        check_inside(inner_target, n + ".target", "edited inner cage", "; grow the outer cage or use discrete mode");
    m.shell = std::make_unique<nested_detail::CagePiece>(shell_rest, shell_edit.V, options.coords, n + " shell");
    m.shell_seed =
        std::make_unique<nested_detail::CagePiece>(shell_edit, shell_rest.V, options.coords, n + " edited shell");
  }
  m.lo = outer.V.colwise().minCoeff().transpose();
  m.hi = outer.V.colwise().maxCoeff().transpose();
  m.scale = (m.hi - m.lo).norm();
}

NestedCageMap::~NestedCageMap() = default;
NestedCageMap::NestedCageMap(NestedCageMap&&) noexcept = default;
NestedCageMap& NestedCageMap::operator=(NestedCageMap&&) noexcept = default;

const NestedCageOptions& NestedCageMap::options() const { return impl_->o; }
double NestedCageMap::scale() const { return impl_->scale; }
Eigen::Vector3d NestedCageMap::lo() const { return impl_->lo; }
Eigen::Vector3d NestedCageMap::hi() const { return impl_->hi; }

bool NestedCageMap::moves() const { return impl_->inner->moves(); }

NestedCageMap::Region NestedCageMap::region(const Eigen::Vector3d& x) const {
  const Impl& m = *impl_;
  if (!m.in_box(x)) return Region::Outside;
  if (m.inner->inside(x)) return Region::Inner;
  return m.outer->inside(x) ? Region::Shell : Region::Outside;
}

Eigen::Vector3d NestedCageMap::forward(const Eigen::Vector3d& x, Eigen::Matrix3d* J) const {
  const Impl& m = *impl_;
  const Region r = region(x);
  if (r == Region::Inner) return m.inner->map(x, J);
  if (r == Region::Shell && m.shell) return m.shell->map(x, J);
  if (J) J->setIdentity();
  return x;
}

NestedCageMap::Inverse NestedCageMap::inverse(const Eigen::Vector3d& y) const {
  const Impl& m = *impl_;
  Inverse r;
  r.x = y;
  if (!m.in_box(y)) return r;
  if (!m.shell) {
    // Discrete: y in the edited part came from the rest inner cage (Newton on the inner map
    // alone: the identity around it would offer y itself); the rest of the rest inner cage was
    // vacated; everything else stays.
    if (m.inner_seed->inside(y)) {
      auto inner = [&](const Eigen::Vector3d& x, Eigen::Matrix3d* J) { return m.inner->map(x, J); };
      return m.newton(inner, y, m.inner_seed->map(y, nullptr), Region::Inner);
    }
    if (m.inner->inside(y)) r.vacated = true, r.region = Region::Inner;
    return r;
  }
  // Continuous: f is one continuous piecewise map; Newton on it (not on one piece, whose
  // extension beyond its region is only C⁰ across the other cage and may have other roots there),
  // seeded in the piece of edited space y lies in.
  const bool in_part = m.inner_seed->inside(y);
  if (!in_part && !m.outer->inside(y)) return r;
  const Eigen::Vector3d seed = in_part ? m.inner_seed->map(y, nullptr) : m.shell_seed->map(y, nullptr);
  auto f = [&](const Eigen::Vector3d& x, Eigen::Matrix3d* J) { return forward(x, J); };
  Inverse g = m.newton(f, y, seed, in_part ? Region::Inner : Region::Shell);
  g.region = region(g.x);
  if (g.converged && g.J.determinant() > 0) return g;
  // Stalled, or converged where f folds (det J ≤ 0: a preimage, not the one the unfolded part
  // of space maps to). Found on the demo's tail lift next to its pivot, where f squeezes the
  // shell (det J down to 0.05) and f's Newton stalls on the kink along the rest inner cage:
  // Newton on each piece alone, smooth on its own side, from the seed, from where f's Newton
  // stopped and from y itself (which found every one of them); a root counts only inside its
  // piece and with det J > 0.
  for (const Region piece : {in_part ? Region::Inner : Region::Shell, in_part ? Region::Shell : Region::Inner}) {
    const nested_detail::CagePiece& p = piece == Region::Inner ? *m.inner : *m.shell;
    auto fp = [&](const Eigen::Vector3d& x, Eigen::Matrix3d* J) { return p.map(x, J); };
    for (const Eigen::Vector3d& start : {seed, Eigen::Vector3d(g.x), y}) {
      Inverse h = m.newton(fp, y, start, piece);
      h.iterations += g.iterations;
      if (h.converged && h.J.determinant() > 0 && region(h.x) == piece) return h;
    }
  }
  return g;
}

CageBinding NestedCageMap::bind(const Eigen::Ref<const Eigen::MatrixX3d>& points,
                                const std::function<void(std::size_t, std::size_t)>& progress) const {
  const Impl& m = *impl_;
  if (m.o.coords != Coords::Mvc)
    throw InvalidInput(m.o.name +
                       ": binding an edit to fit its inner cage needs mean value coordinates (\"coords\": \"mvc\")");
  const std::size_t nv = static_cast<std::size_t>(m.inner->mvc().vertices());
  const std::size_t no = m.shell ? static_cast<std::size_t>(m.shell->mvc().vertices()) - nv : 0;
  const CageBinding::Evaluator eval = [&m, nv, no](const Eigen::Vector3d& x, double* w, double* g) -> double {
    thread_local MvcEvaluator::Scratch s;
    thread_local std::vector<double> ws, gs;
    std::fill(w, w + nv, 0.0), std::fill(g, g + 3 * nv, 0.0);
    if (!m.in_box(x)) return 0;
    // The inner piece where its classification says inside (as region() decides).
    if (m.inner->mvc().evaluate(x, w, g, s, true) >= 0.5) return 1;
    std::fill(w, w + nv, 0.0), std::fill(g, g + 3 * nv, 0.0);
    if (!m.shell || !m.outer->inside(x)) return 0;
    // The shell cage: the outer cage's vertices first, then the inner ones'.
    ws.resize(no + nv), gs.resize(3 * (no + nv));
    m.shell->mvc().evaluate(x, ws.data(), gs.data(), s);
    std::copy(ws.begin() + static_cast<std::ptrdiff_t>(no), ws.end(), w);
    std::copy(gs.begin() + static_cast<std::ptrdiff_t>(3 * no), gs.end(), g);
    return 1;
  };
  return CageBinding::bind(nv, points, eval, progress);
}

}  // namespace sd
