#include <sd/core/cage/verify.h>
#include <sd/core/coords/check.h>
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/coords/nested.h>
#include <sd/core/error.h>

#include <Eigen/LU>

#include <cmath>
#include <string>
#include <vector>

namespace sd {

namespace {

// One cage, its coordinates and the displacement of each basis element for an edit: x ↦ x + Σ c_j Δ_j.
class CagePiece {
 public:
  CagePiece(const Mesh& rest, const Eigen::MatrixX3d& target, Coords kind, const std::string& what) : kind_(kind) {
    mvc_ = std::make_unique<MvcEvaluator>(rest, what);  // checks the cage; classifies points for both kinds
    moves_ = !(target.array() == rest.V.array()).all();
    if (kind == Coords::Green) {
      green_ = std::make_unique<GreenEvaluator>(rest, what);
      Mesh t = rest;
      t.V = target;
      delta_.resize(rest.V.rows() + rest.F.rows(), 3);
      delta_.topRows(rest.V.rows()) = target - rest.V;
      const Eigen::MatrixX3d n = GreenEvaluator::normals(rest), n_t = GreenEvaluator::normals(t);
      const Eigen::VectorXd s = GreenEvaluator::stretch(rest, t);
      for (Eigen::Index j = 0; j < rest.F.rows(); ++j) delta_.row(rest.V.rows() + j) = s(j) * n_t.row(j) - n.row(j);
    } else {
      delta_ = target - rest.V;
    }
    h_ = 1e-6 * mvc_->scale();
  }

  bool moves() const { return moves_; }

  // Whether x is inside the cage (mean value coordinates' classification: ½ on it counts as inside).
  bool inside(const Eigen::Vector3d& x) const {
    thread_local MvcEvaluator::Scratch s;
    thread_local std::vector<double> w;
    w.resize(static_cast<std::size_t>(mvc_->vertices()));
    return mvc_->evaluate(x, w.data(), nullptr, s, true) >= 0.5;
  }

  // x + Σ c_j(x) Δ_j and, when asked, its Jacobian.
  Eigen::Vector3d map(const Eigen::Vector3d& x, Eigen::Matrix3d* J) const {
    if (!moves_) {
      if (J) J->setIdentity();
      return x;
    }
    if (kind_ == Coords::Mvc) {
      thread_local MvcEvaluator::Scratch s;
      thread_local std::vector<double> w, g;
      const std::size_t V = static_cast<std::size_t>(mvc_->vertices());
      w.resize(V), g.resize(3 * V);
      mvc_->evaluate(x, w.data(), J ? g.data() : nullptr, s);
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      for (std::size_t i = 0; i < V; ++i) d += w[i] * delta_.row(static_cast<Eigen::Index>(i)).transpose();
      if (J) {
        J->setIdentity();
        for (std::size_t i = 0; i < V; ++i)
          *J += delta_.row(static_cast<Eigen::Index>(i)).transpose() * Eigen::RowVector3d(g[3 * i], g[3 * i + 1], g[3 * i + 2]);
      }
      return x + d;
    }
    const Eigen::Vector3d y = x + green_displacement(x);
    if (J)
      for (int a = 0; a < 3; ++a) {
        Eigen::Vector3d p = x, m = x;
        p(a) += h_, m(a) -= h_;
        J->col(a) = (p + green_displacement(p) - (m + green_displacement(m))) / (2 * h_);
      }
    return y;
  }

 private:
  Eigen::Vector3d green_displacement(const Eigen::Vector3d& x) const {
    thread_local GreenEvaluator::Scratch s;
    thread_local std::vector<double> phi, psi;
    const Eigen::Index V = green_->vertices(), F = green_->faces();
    phi.resize(static_cast<std::size_t>(V)), psi.resize(static_cast<std::size_t>(F));
    green_->evaluate(x, phi.data(), psi.data(), s);
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (Eigen::Index i = 0; i < V; ++i) d += phi[static_cast<std::size_t>(i)] * delta_.row(i).transpose();
    for (Eigen::Index j = 0; j < F; ++j) d += psi[static_cast<std::size_t>(j)] * delta_.row(V + j).transpose();
    return d;
  }

  Coords kind_;
  std::unique_ptr<MvcEvaluator> mvc_;
  std::unique_ptr<GreenEvaluator> green_;
  Eigen::MatrixX3d delta_;
  double h_ = 0;
  bool moves_ = false;
};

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

struct NestedCageMap::Impl {
  NestedCageOptions o;
  std::unique_ptr<CagePiece> inner, shell;          // rest → edited
  std::unique_ptr<CagePiece> inner_seed, shell_seed;  // edited → rest (the inverse's starting points)
  std::unique_ptr<CagePiece> outer;                 // classification only
  Eigen::Vector3d lo, hi;
  double scale = 0;

  // Solves f(x) = y by Newton from `seed`, halving steps that do not reduce the residual.
  template <class Map>
  Inverse newton(const Map& f, const Eigen::Vector3d& y, const Eigen::Vector3d& seed, Region region) const {
    Inverse r;
    r.region = region;
    r.x = seed;
    const double tol = o.tolerance * scale;
    Eigen::Matrix3d J;
    Eigen::Vector3d res = f(r.x, &J) - y;
    double norm = res.norm();
    r.converged = norm <= tol;
    r.J = J;
    while (!r.converged && r.iterations < o.max_iterations) {
      ++r.iterations;
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(J);
      if (!lu.isInvertible()) break;
      const Eigen::Vector3d step = lu.solve(res);
      double t = 1;
      Eigen::Vector3d x_new, res_new;
      Eigen::Matrix3d J_new;
      for (int halving = 0; halving < 12; ++halving, t *= 0.5) {
        x_new = r.x - t * step;
        res_new = f(x_new, &J_new) - y;
        if (res_new.norm() < norm) break;
      }
      if (!(res_new.norm() < norm)) break;  // no progress: leave it unconverged
      r.x = x_new, J = J_new, res = res_new, norm = res.norm();
      r.converged = norm <= tol;
      r.J = J;
    }
    return r;
  }

  bool in_box(const Eigen::Vector3d& x) const { return (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all(); }
};

NestedCageMap::NestedCageMap(const Mesh& inner, const Eigen::MatrixX3d& inner_target, const Mesh& outer, const NestedCageOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.o = options;
  const std::string& n = options.name;
  if (!(options.tolerance > 0) || options.max_iterations < 0) throw InvalidInput(n + ": the Newton tolerance must be positive");
  check_cage(inner, n + ".inner");
  check_cage(outer, n + ".outer");
  Mesh target = inner;
  target.V = inner_target;
  check_cage_target(inner, target, n + ".inner", n + ".target");
  check_cage(target, n + ".target");
  m.outer = std::make_unique<CagePiece>(outer, outer.V, Coords::Mvc, n + ".outer");
  // The outer cage strictly contains the inner one (and, continuous, the edited one): every
  // vertex inside and no faces crossing (the shell cage is then a simple closed surface).
  auto check_inside = [&](const Eigen::MatrixX3d& V, const std::string& where, const std::string& what, const std::string& hint) {
    int out = 0;
    for (Eigen::Index i = 0; i < V.rows(); ++i) out += !m.outer->inside(V.row(i).transpose());
    if (out)
      throw InvalidInput(where + ": outer cage does not strictly contain the " + what + " (" + std::to_string(out) + " of its " +
                         std::to_string(V.rows()) + " vertices outside)" + hint);
    const Mesh s = shell_cage(outer, inner, V);
    if (const auto p = first_self_intersection(s))
      throw InvalidInput(where + ": outer cage does not strictly contain the " + what + " (outer and inner faces cross)" + hint);
    return s;
  };
  const Mesh shell_rest = check_inside(inner.V, n + ".outer", "inner cage", "");
  m.inner = std::make_unique<CagePiece>(inner, inner_target, options.coords, n + ".inner");
  m.inner_seed = std::make_unique<CagePiece>(target, inner.V, options.coords, n + ".target");
  if (options.mode == NestedMode::Continuous) {
    const Mesh shell_edit = check_inside(inner_target, n + ".target", "edited inner cage", "; grow the outer cage or use discrete mode");
    m.shell = std::make_unique<CagePiece>(shell_rest, shell_edit.V, options.coords, n + " shell");
    m.shell_seed = std::make_unique<CagePiece>(shell_edit, shell_rest.V, options.coords, n + " edited shell");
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
  return g;
}

}  // namespace sd
