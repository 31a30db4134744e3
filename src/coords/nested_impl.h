#pragma once
// Private to src/coords: the pieces of a nested-cage map, shared by nested.cpp (the map and its
// exact inverse) and nested_grid.cpp (the precomputed inverse).
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/coords/nested.h>

#include <Eigen/LU>
#include <memory>
#include <string>
#include <vector>

namespace sd::nested_detail {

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
  const MvcEvaluator& mvc() const { return *mvc_; }
  const Mesh& cage() const { return mvc_->cage(); }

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
          *J += delta_.row(static_cast<Eigen::Index>(i)).transpose() *
                Eigen::RowVector3d(g[3 * i], g[3 * i + 1], g[3 * i + 2]);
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

}  // namespace sd::nested_detail

namespace sd {

struct NestedCageMap::Impl {
  NestedCageOptions o;
  std::unique_ptr<nested_detail::CagePiece> inner, shell;            // rest → edited
  std::unique_ptr<nested_detail::CagePiece> inner_seed, shell_seed;  // edited → rest (the inverse's starting points)
  std::unique_ptr<nested_detail::CagePiece> outer;                   // classification only
  Eigen::Vector3d lo, hi;
  double scale = 0;

  // Solves f(x) = y by Newton from `seed`, halving steps that do not reduce the residual.
  template <class Map>
  // `tolerance` (× scale) overrides the options' when positive.
  Inverse newton(const Map& f, const Eigen::Vector3d& y, const Eigen::Vector3d& seed, Region region,
                 double tolerance = 0) const {
    Inverse r;
    r.region = region;
    r.x = seed;
    const double tol = (tolerance > 0 ? tolerance : o.tolerance) * scale;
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

  bool in_box(const Eigen::Vector3d& x) const {
    return (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all();
  }
};

}  // namespace sd
