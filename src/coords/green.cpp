#include <sd/core/coords/check.h>
#include <sd/core/coords/green.h>
#include <sd/core/error.h>
#include <sd/core/mesh/mesh.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>

namespace sd {

GreenEvaluator::GreenEvaluator(const Mesh& cage, const std::string& what) : cage_(cage) {
  check_cage(cage_, what);
  scale_ = (cage_.V.colwise().maxCoeff() - cage_.V.colwise().minCoeff()).norm();
  const Eigen::Index nf = cage_.F.rows();
  std::map<std::pair<int, int>, int> index;
  std::vector<std::pair<int, int>> edges;
  face_edge_.resize(nf, 3);
  n_.resize(nf, 3);
  area2_.resize(nf);
  nu_.resize(static_cast<std::size_t>(nf));
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Vector3d v[3] = {cage_.V.row(cage_.F(f, 0)).transpose(), cage_.V.row(cage_.F(f, 1)).transpose(),
                                  cage_.V.row(cage_.F(f, 2)).transpose()};
    const Eigen::Vector3d c = (v[1] - v[0]).cross(v[2] - v[0]);
    area2_(f) = c.norm();
    const Eigen::Vector3d n = c / area2_(f);
    n_.row(f) = n.transpose();
    for (int k = 0; k < 3; ++k) {
      const int a = cage_.F(f, k), b = cage_.F(f, (k + 1) % 3);
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      auto [it, fresh] = index.emplace(key, static_cast<int>(edges.size()));
      if (fresh) edges.push_back(key);
      face_edge_(f, k) = it->second;
      nu_[static_cast<std::size_t>(f)].col(k) =
          (v[(k + 1) % 3] - v[k]).cross(n).normalized();  // outward for a CCW face
    }
  }
  edges_.resize(static_cast<Eigen::Index>(edges.size()), 2);
  for (std::size_t e = 0; e < edges.size(); ++e)
    edges_.row(static_cast<Eigen::Index>(e)) << edges[e].first, edges[e].second;
}

Eigen::MatrixX3d GreenEvaluator::normals(const Mesh& cage) {
  Eigen::MatrixX3d N(cage.F.rows(), 3);
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
    const Eigen::Vector3d a = cage.V.row(cage.F(f, 0)), b = cage.V.row(cage.F(f, 1)), c = cage.V.row(cage.F(f, 2));
    N.row(f) = (b - a).cross(c - a).normalized().transpose();
  }
  return N;
}

Eigen::VectorXd GreenEvaluator::stretch(const Mesh& rest, const Mesh& target) {
  Eigen::VectorXd s(rest.F.rows());
  for (Eigen::Index f = 0; f < rest.F.rows(); ++f) {
    const Eigen::Vector3d a = rest.V.row(rest.F(f, 0)), u = Eigen::Vector3d(rest.V.row(rest.F(f, 1))) - a,
                          v = Eigen::Vector3d(rest.V.row(rest.F(f, 2))) - a;
    const Eigen::Vector3d a2 = target.V.row(rest.F(f, 0)), u2 = Eigen::Vector3d(target.V.row(rest.F(f, 1))) - a2,
                          v2 = Eigen::Vector3d(target.V.row(rest.F(f, 2))) - a2;
    const double q =
        u2.squaredNorm() * v.squaredNorm() - 2 * u2.dot(v2) * u.dot(v) + v2.squaredNorm() * u.squaredNorm();
    s(f) = std::sqrt(std::max(q, 0.0)) / (std::sqrt(8.0) * 0.5 * u.cross(v).norm());
  }
  return s;
}

double GreenEvaluator::evaluate(const Eigen::Vector3d& x, double* phi, double* psi, Scratch& s) const {
  const Eigen::Index nv = cage_.V.rows(), nf = cage_.F.rows(), ne = edges_.rows();
  s.edge.resize(static_cast<std::size_t>(ne));
  // L_e = ∫_e dl / r = ln((R_b + s_b) / (R_a + s_a)), s the coordinate along the edge from the foot
  // of x; the equal ln((R_a − s_a) / (R_b − s_b)) where R + s would cancel.
  for (Eigen::Index e = 0; e < ne; ++e) {
    const Eigen::Vector3d a = cage_.V.row(edges_(e, 0)).transpose() - x, b = cage_.V.row(edges_(e, 1)).transpose() - x;
    const Eigen::Vector3d t = (b - a).normalized();
    const double sa = a.dot(t), sb = b.dot(t), ra = a.norm(), rb = b.norm();
    double L;
    if (sa + sb >= 0)
      L = (ra + sa > 0) ? std::log((rb + sb) / (ra + sa)) : 0.0;
    else
      L = (rb - sb > 0) ? std::log((ra - sa) / (rb - sb)) : 0.0;
    s.edge[static_cast<std::size_t>(e)] = std::isfinite(L) ? L : 0.0;  // x on the edge: its d_e and ν-term vanish
  }
  std::fill(phi, phi + nv, 0.0);
  double total = 0;
  constexpr double k4pi = 1.0 / (4.0 * M_PI);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int id[3] = {cage_.F(f, 0), cage_.F(f, 1), cage_.F(f, 2)};
    const Eigen::Vector3d p[3] = {cage_.V.row(id[0]).transpose() - x, cage_.V.row(id[1]).transpose() - x,
                                  cage_.V.row(id[2]).transpose() - x};
    const Eigen::Vector3d n = n_.row(f).transpose();
    const double h = p[0].dot(n);
    // Signed solid angle (Van Oosterom & Strackee), same sign as h.
    const double r0 = p[0].norm(), r1 = p[1].norm(), r2 = p[2].norm();
    const double det = p[0].dot(p[1].cross(p[2]));
    const double omega =
        2 * std::atan2(det, r0 * r1 * r2 + p[0].dot(p[1]) * r2 + p[1].dot(p[2]) * r0 + p[2].dot(p[0]) * r1);
    const Eigen::Matrix3d& nu = nu_[static_cast<std::size_t>(f)];
    double dl = 0;
    Eigen::Vector3d nl = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const double L = s.edge[static_cast<std::size_t>(face_edge_(f, k))];
      dl += p[k].dot(nu.col(k)) * L;  // d_e: in-plane distance from the foot of x to edge k's line
      nl += nu.col(k) * L;
    }
    psi[f] = k4pi * (dl - std::abs(h) * std::abs(omega));
    const Eigen::Vector3d u = k4pi * (omega * n - nl);
    for (int l = 0; l < 3; ++l) phi[id[l]] += p[(l + 1) % 3].cross(p[(l + 2) % 3]).dot(u) / area2_(f);
    total += omega;
  }
  return total * k4pi;
}

}  // namespace sd
