#include <sd/core/cage_coords.h>
#include <sd/core/error.h>
#include <sd/core/mesh_check.h>

#include <Eigen/Geometry>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>

namespace sd {

void check_cage(const Mesh& cage, const std::string& what) {
  if (cage.F.rows() == 0) throw InvalidInput(what + ": no faces");
  const MeshReport r = check_mesh(cage);
  if (!r.is_closed_outward_manifold())
    throw InvalidInput(what + ": a cage must be a closed, manifold, outward-oriented triangle mesh (" + r.summary() + ")");
}

void mean_value_coordinates(const Mesh& cage, const Eigen::Vector3d& x, Eigen::VectorXd& w, double scale) {
  const Eigen::Index nv = cage.V.rows();
  w.setZero(nv);
  if (!(scale > 0)) scale = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  const double eps_d = 1e-12 * scale;  // "at a vertex"
  const double eps_a = 1e-12;          // angular tolerance (on a face, in its plane)
  // Unit directions and distances to the vertices.
  Eigen::Matrix<double, 3, Eigen::Dynamic> u(3, nv);
  Eigen::VectorXd d(nv);
  for (Eigen::Index i = 0; i < nv; ++i) {
    const Eigen::Vector3d p = cage.V.row(i).transpose() - x;
    d(i) = p.norm();
    if (d(i) < eps_d) {
      w(i) = 1;  // at a vertex: its delta
      return;
    }
    u.col(i) = p / d(i);
  }
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
    const int id[3] = {cage.F(f, 0), cage.F(f, 1), cage.F(f, 2)};
    const Eigen::Vector3d uk[3] = {u.col(id[0]), u.col(id[1]), u.col(id[2])};
    // e_k = u_{k+1} × u_{k+2}: |e_k| = sin θ_k, θ_k the arc opposite u_k.
    Eigen::Vector3d e[3];
    double theta[3], sin_t[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& a = uk[(k + 1) % 3];
      const Eigen::Vector3d& b = uk[(k + 2) % 3];
      e[k] = a.cross(b);
      sin_t[k] = e[k].norm();
      theta[k] = 2.0 * std::atan2((a - b).norm(), (a + b).norm());
    }
    const double h = 0.5 * (theta[0] + theta[1] + theta[2]);
    if (M_PI - h < eps_a) {
      // On the triangle: its 2D barycentric coordinates.
      w.setZero();
      double sum = 0;
      for (int k = 0; k < 3; ++k) {
        const double b = std::sin(theta[k]) * d(id[(k + 2) % 3]) * d(id[(k + 1) % 3]);
        w(id[k]) = b;
        sum += b;
      }
      w /= sum;
      return;
    }
    const double det = uk[0].dot(e[0]);
    if (std::abs(det) <= 1e-15) continue;  // in the triangle's plane but outside it: no contribution
    // Cosine of the spherical angle at u_k, from the edge normals (accurate where the
    // half-angle formula and sqrt(1 − c²) lose digits: near faces and far away).
    double c[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& n1 = e[(k + 2) % 3];
      const Eigen::Vector3d& n2 = e[(k + 1) % 3];
      const double den = sin_t[(k + 2) % 3] * sin_t[(k + 1) % 3];
      c[k] = den > 0 ? -n1.dot(n2) / den : 1.0;
    }
    // Ju et al.: w_k += (θ_k − c_{k+1} θ_{k−1} − c_{k−1} θ_{k+1}) / (d_k sin θ_{k+1} s_{k−1}), and
    // sin θ_{k+1} s_{k−1} = det / sin θ_k (spherical law of sines), so no s is ever formed.
    for (int k = 0; k < 3; ++k) {
      const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
      w(id[k]) += (theta[k] - c[k1] * theta[k2] - c[k2] * theta[k1]) * sin_t[k] / (d(id[k]) * det);
    }
  }
  w /= w.sum();
}

WeightMatrix mean_value_coordinates(const Mesh& cage, const Eigen::Ref<const Eigen::MatrixX3d>& points) {
  check_cage(cage);
  const double scale = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  WeightMatrix W(points.rows(), cage.V.rows());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, points.rows(), 64), [&](const tbb::blocked_range<Eigen::Index>& r) {
    Eigen::VectorXd w;
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      mean_value_coordinates(cage, points.row(i).transpose(), w, scale);
      W.row(i) = w.transpose();
    }
  });
  return W;
}

}  // namespace sd
