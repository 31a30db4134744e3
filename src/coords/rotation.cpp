#include <sd/core/coords/rotation.h>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace sd {

Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& J) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);  // weakest direction
  return U * V.transpose();
}

}  // namespace sd
