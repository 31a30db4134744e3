#include <sd/core/mesh/winding.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>

#include <cmath>

namespace sd {

double winding_number(const Mesh& m, const Eigen::Vector3d& p) {
  double total = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose() - p;
    const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose() - p;
    const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose() - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2.0 * std::atan2(num, den);  // solid angle of the triangle
  }
  return total / (4.0 * M_PI);
}

Eigen::VectorXd winding_numbers(const Mesh& m, const Eigen::Ref<const Eigen::MatrixX3d>& points) {
  Eigen::VectorXd w(points.rows());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, points.rows(), 64), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) w(i) = winding_number(m, points.row(i).transpose());
  });
  return w;
}

}  // namespace sd
