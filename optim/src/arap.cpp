#include <sd/core/coords/rotation.h>
#include <sd/core/error.h>
#include <sd/optim/arap.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "costs.h"

namespace sd {

std::vector<ArapEdge> arap_edges(const Mesh& rest, EdgeWeights weights) {
  if (rest.V.rows() == 0 || rest.F.rows() == 0) throw InvalidInput("ARAP: the cage is empty");
  std::map<std::pair<int, int>, double> w;  // undirected edge (min, max) → weight
  for (Eigen::Index f = 0; f < rest.F.rows(); ++f) {
    const int id[3] = {rest.F(f, 0), rest.F(f, 1), rest.F(f, 2)};
    if (id[0] == id[1] || id[1] == id[2] || id[2] == id[0])
      throw InvalidInput("ARAP: face " + std::to_string(f) + " repeats a vertex");
    for (int k = 0; k < 3; ++k) {
      const int a = id[(k + 1) % 3], b = id[(k + 2) % 3], o = id[k];  // edge (a, b), opposite corner o
      double add = 1;
      if (weights == EdgeWeights::Cotangent) {
        const Eigen::Vector3d u = rest.V.row(a) - rest.V.row(o), v = rest.V.row(b) - rest.V.row(o);
        const double s = u.cross(v).norm();
        add = s > 0 ? 0.5 * u.dot(v) / s : 0.0;  // ½ cot of the angle at o
      }
      double& slot = w[{std::min(a, b), std::max(a, b)}];
      slot = weights == EdgeWeights::Cotangent ? slot + add : 1.0;
    }
  }
  std::vector<ArapEdge> edges;
  edges.reserve(2 * w.size());
  for (const auto& [e, weight] : w) {
    const double c = std::max(weight, 0.0);
    edges.push_back({e.first, e.second, c});
    edges.push_back({e.second, e.first, c});
  }
  return edges;
}

std::vector<Eigen::Matrix3d> arap_rotations(const Mesh& rest, const Mesh& deformed,
                                            const std::vector<ArapEdge>& edges) {
  if (deformed.V.rows() != rest.V.rows()) throw InvalidInput("ARAP: the deformed cage has another vertex count");
  std::vector<Eigen::Matrix3d> S(static_cast<std::size_t>(rest.V.rows()), Eigen::Matrix3d::Zero());
  for (const ArapEdge& e : edges) {
    const Eigen::Vector3d e0 = (rest.V.row(e.i) - rest.V.row(e.j)).transpose(),
                          e1 = (deformed.V.row(e.i) - deformed.V.row(e.j)).transpose();
    S[static_cast<std::size_t>(e.i)] += e.weight * e1 * e0.transpose();  // R maximizing tr(Rᵀ S): its polar rotation
  }
  std::vector<Eigen::Matrix3d> R(S.size());
  for (std::size_t i = 0; i < S.size(); ++i) R[i] = S[i].isZero(0) ? Eigen::Matrix3d::Identity() : polar_rotation(S[i]);
  return R;
}

double arap_energy(const Mesh& rest, const Mesh& deformed, const std::vector<ArapEdge>& edges) {
  const std::vector<Eigen::Matrix3d> R = arap_rotations(rest, deformed, edges);
  double E = 0;
  for (const ArapEdge& e : edges) {
    const Eigen::Vector3d e0 = (rest.V.row(e.i) - rest.V.row(e.j)).transpose(),
                          e1 = (deformed.V.row(e.i) - deformed.V.row(e.j)).transpose();
    E += e.weight * (e1 - R[static_cast<std::size_t>(e.i)] * e0).squaredNorm();
  }
  return E;
}

bool ArapEdgeCost::Evaluate(double const* const* p, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> vi(p[0]), vj(p[1]);
  const double w = p[2][0];
  const Eigen::Vector3d u(p[2][1], p[2][2], p[2][3]);
  // R(q)e for a unit quaternion: e + 2w (u × e) + 2 u × (u × e).
  const Eigen::Vector3d uxe = u.cross(e_);
  const Eigen::Vector3d Re = e_ + 2 * w * uxe + 2 * u.cross(uxe);
  Eigen::Map<Eigen::Vector3d> r(residuals);
  r = s_ * ((vi - vj) - Re);
  if (!jacobians) return true;
  using RowMajor3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  if (jacobians[0]) {
    Eigen::Map<RowMajor3> J0(jacobians[0]);
    J0 = s_ * RowMajor3::Identity();
  }
  if (jacobians[1]) {
    Eigen::Map<RowMajor3> J1(jacobians[1]);
    J1 = -s_ * RowMajor3::Identity();
  }
  if (jacobians[2]) {
    // ∂(R e)/∂w = 2 u × e; ∂(R e)/∂u = −2w [e]× + 2((u·e) I + u eᵀ − 2 e uᵀ).
    Eigen::Matrix3d ex;
    ex << 0, -e_.z(), e_.y(), e_.z(), 0, -e_.x(), -e_.y(), e_.x(), 0;
    const Eigen::Matrix3d du =
        -2 * w * ex + 2 * (u.dot(e_) * Eigen::Matrix3d::Identity() + u * e_.transpose() - 2 * e_ * u.transpose());
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> J(jacobians[2]);
    J.col(0) = -s_ * 2 * uxe;
    J.rightCols(3) = -s_ * du;
  }
  return true;
}

}  // namespace sd

namespace sd {

LaplacianCost::LaplacianCost(const Eigen::Vector3d& rest_i, std::vector<Eigen::Vector3d> rest_neighbours, double weight)
    : x_(rest_i), n_(std::move(rest_neighbours)), s_(std::sqrt(weight)) {
  if (n_.empty()) throw InvalidInput("Laplacian: a vertex without neighbours");
  set_num_residuals(3);
  for (std::size_t k = 0; k <= n_.size(); ++k) mutable_parameter_block_sizes()->push_back(3);
}

bool LaplacianCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double inv = 1.0 / double(n_.size());
  Eigen::Vector3d r = Eigen::Map<const Eigen::Vector3d>(parameters[0]) - x_;
  for (std::size_t k = 0; k < n_.size(); ++k) r -= inv * (Eigen::Map<const Eigen::Vector3d>(parameters[k + 1]) - n_[k]);
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = s_ * r;
  if (jacobians)
    for (std::size_t k = 0; k <= n_.size(); ++k)
      if (jacobians[k]) {
        Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Jk(jacobians[k]);
        Jk = (k == 0 ? s_ : -s_ * inv) * Eigen::Matrix3d::Identity();
      }
  return true;
}

}  // namespace sd
