#include <sd/splat/sh.h>
#include <sd/splat/transport.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <array>
#include <cmath>

namespace sd {

void sh_basis(int degree, const Eigen::Vector3d& d, double out[16]) {
  const double x = d.x(), y = d.y(), z = d.z();
  out[0] = kShC0;
  if (degree < 1) return;
  out[1] = -kShC1 * y;
  out[2] = kShC1 * z;
  out[3] = -kShC1 * x;
  if (degree < 2) return;
  const double xx = x * x, yy = y * y, zz = z * z;
  out[4] = kShC2[0] * x * y;
  out[5] = kShC2[1] * y * z;
  out[6] = kShC2[2] * (2 * zz - xx - yy);
  out[7] = kShC2[3] * x * z;
  out[8] = kShC2[4] * (xx - yy);
  if (degree < 3) return;
  out[9] = kShC3[0] * y * (3 * xx - yy);
  out[10] = kShC3[1] * x * y * z;
  out[11] = kShC3[2] * y * (4 * zz - xx - yy);
  out[12] = kShC3[3] * z * (2 * zz - 3 * xx - 3 * yy);
  out[13] = kShC3[4] * x * (4 * zz - xx - yy);
  out[14] = kShC3[5] * z * (xx - yy);
  out[15] = kShC3[6] * x * (xx - 3 * yy);
}

namespace {
// Fixed sample directions and, per band, the least-squares operator P = (AᵀA)⁻¹Aᵀ of the basis
// matrix A at them. A band's span is closed under rotation, so matching the rotated band at these
// 16 directions determines it exactly (16 > 2l+1 keeps A well conditioned whatever the band).
constexpr int kDirs = 16;
struct BandFit {
  std::array<Eigen::Vector3d, kDirs> dirs;
  Eigen::Matrix<double, 3, kDirs> p1;
  Eigen::Matrix<double, 5, kDirs> p2;
  Eigen::Matrix<double, 7, kDirs> p3;
  BandFit() {
    for (int k = 0; k < kDirs; ++k) {
      // A spiral with an irrational twist (golden angle), offset so no two directions are antipodal.
      const double zc = 1 - (2 * k + 1.0) / kDirs, r = std::sqrt(1 - zc * zc), phi = 0.3 + k * 2.399963229728653;
      dirs[k] = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), zc);
    }
    Eigen::Matrix<double, kDirs, 3> a1;
    Eigen::Matrix<double, kDirs, 5> a2;
    Eigen::Matrix<double, kDirs, 7> a3;
    fill(dirs, a1, a2, a3);
    p1 = (a1.transpose() * a1).inverse() * a1.transpose();
    p2 = (a2.transpose() * a2).inverse() * a2.transpose();
    p3 = (a3.transpose() * a3).inverse() * a3.transpose();
  }
  template <class D>
  static void fill(const D& dirs, Eigen::Matrix<double, kDirs, 3>& a1, Eigen::Matrix<double, kDirs, 5>& a2,
                   Eigen::Matrix<double, kDirs, 7>& a3) {
    for (int k = 0; k < kDirs; ++k) {
      double b[16];
      sh_basis(3, dirs[k], b);
      a1.row(k) << b[1], b[2], b[3];
      a2.row(k) = Eigen::Map<const Eigen::Matrix<double, 1, 5>>(b + 4);
      a3.row(k) = Eigen::Map<const Eigen::Matrix<double, 1, 7>>(b + 9);
    }
  }
};
const BandFit& band_fit() {
  static const BandFit fit;
  return fit;
}
}  // namespace

ShRotation sh_rotation(const Eigen::Matrix3d& R, int degree) {
  ShRotation out;
  // Band 1 is (−y, z, −x)·C1 = C1·P d, so Y1(d)·c' = Y1(Rᵀd)·c gives c' = P R Pᵀ c exactly.
  Eigen::Matrix3d P;
  P << 0, -1, 0, 0, 0, 1, -1, 0, 0;
  out.band1 = P * R * P.transpose();
  if (degree < 2) {
    out.band2.setIdentity(), out.band3.setIdentity();
    return out;
  }
  const BandFit& f = band_fit();
  std::array<Eigen::Vector3d, kDirs> turned;
  for (int k = 0; k < kDirs; ++k) turned[k] = R.transpose() * f.dirs[k];
  Eigen::Matrix<double, kDirs, 3> b1;
  Eigen::Matrix<double, kDirs, 5> b2;
  Eigen::Matrix<double, kDirs, 7> b3;
  BandFit::fill(turned, b1, b2, b3);
  // New coefficients c' with Y(d_k)·c' = Y(Rᵀ d_k)·c at the sample directions.
  out.band2 = f.p2 * b2;
  out.band3 = degree >= 3 ? Eigen::Matrix<double, 7, 7>(f.p3 * b3) : Eigen::Matrix<double, 7, 7>::Identity();
  return out;
}

void rotate_sh(float* coeffs, int degree, const ShRotation& rot) {
  for (int c = 0; c < 3; ++c) {
    auto apply = [&](int first, const auto& M) {
      constexpr int n = std::decay_t<decltype(M)>::RowsAtCompileTime;
      Eigen::Matrix<double, n, 1> v;
      for (int k = 0; k < n; ++k) v(k) = coeffs[3 * (first + k) + c];
      const Eigen::Matrix<double, n, 1> r = M * v;
      for (int k = 0; k < n; ++k) coeffs[3 * (first + k) + c] = static_cast<float>(r(k));
    };
    if (degree >= 1) apply(1, rot.band1);
    if (degree >= 2) apply(4, rot.band2);
    if (degree >= 3) apply(9, rot.band3);
  }
}

bool transport_gaussian(Gaussians& g, Eigen::Index i, const Eigen::Vector3d& mu, const Eigen::Matrix3d& J) {
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  const Eigen::Matrix3d R = q.toRotationMatrix();
  const Eigen::Vector3d s = g.log_scales.row(i).cast<double>().array().exp().transpose();
  const Eigen::Matrix3d M = J * R * s.asDiagonal();
  // Σ' = M Mᵀ = U Σ² Uᵀ: rotation U (made proper), scales the singular values.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU);
  const Eigen::Matrix3d U0 = svd.matrixU();
  const Eigen::Vector3d sigma0 = svd.singularValues();
  // The SVD sorts the axes by size; give each new axis the slot of the old axis it came from
  // (the permutation that best aligns them) and the same orientation, so a small edit changes
  // the stored rotation and scales a little (an identity edit not at all) instead of relabelling.
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  const Eigen::Matrix3d JR = J * R;
  int best = 0;
  double best_score = -1;
  for (int p = 0; p < 6; ++p) {
    double score = 0;
    for (int k = 0; k < 3; ++k) score += std::abs(U0.col(kPerm[p][k]).dot(JR.col(k).normalized()));
    if (score > best_score) best_score = score, best = p;
  }
  Eigen::Matrix3d U;
  Eigen::Vector3d sigma;
  for (int k = 0; k < 3; ++k) {
    U.col(k) = U0.col(kPerm[best][k]);
    sigma(k) = sigma0(kPerm[best][k]);
    if (U.col(k).dot(JR.col(k)) < 0) U.col(k) = -U.col(k);
  }
  if (U.determinant() < 0) {
    // A mirror (det J < 0): flip the axis least aligned with its old direction.
    int weakest = 0;
    for (int k = 1; k < 3; ++k)
      if (std::abs(U.col(k).dot(JR.col(k).normalized())) < std::abs(U.col(weakest).dot(JR.col(weakest).normalized())))
        weakest = k;
    U.col(weakest) = -U.col(weakest);
  }
  const double floor = std::max(sigma.maxCoeff(), 1e-300) * 1e-12;
  Eigen::Quaterniond qn(U);
  qn.normalize();
  if (qn.coeffs().dot(q.coeffs()) < 0) qn.coeffs() = -qn.coeffs();  // the old quaternion's hemisphere
  g.means.row(i) = mu.cast<float>().transpose();
  g.rotations.row(i) << static_cast<float>(qn.w()), static_cast<float>(qn.x()), static_cast<float>(qn.y()),
      static_cast<float>(qn.z());
  for (int k = 0; k < 3; ++k) g.log_scales(i, k) = static_cast<float>(std::log(std::max(sigma(k), floor)));
  if (g.sh_degree > 0) rotate_sh(&g.sh(i, 0), g.sh_degree, sh_rotation(polar_rotation(J), g.sh_degree));
  return J.determinant() > 0;
}

}  // namespace sd
