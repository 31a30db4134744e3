#include <sd/core/error.h>
#include <sd/splat/rasterizer.h>  // simd_supported
#include <sd/splat/sh.h>
#include <sd/splat/transport.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <array>
#include <cmath>

#include "transport_kernel.h"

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
// Bands 2 and 3 of the rotation from 7 fixed directions d_k: a band's span is closed under
// rotation, so the rotated band is the one that matches Y(Rᵀ d_k)·c at them. Band 3 has 7 basis
// functions: the 7×7 system is square (its inverse precomputed); band 2 takes the least-squares
// operator of the same 7 directions. The directions are picked once, greedily from a spiral, for
// the best conditioned band-3 matrix (cond ≈ 3, tests/splat/test_transport.cpp). Against the 16-
// direction least-squares fit this replaced: the same matrices to 1e-14, 2.6× less time.
constexpr int kDirs = 7;
struct BandFit {
  std::array<Eigen::Vector3d, kDirs> dirs;
  Eigen::Matrix<double, 5, kDirs> p2;
  Eigen::Matrix<double, 7, kDirs> p3;
  double condition = 0;         // of the band-3 matrix
  detail::ShBandTables tables;  // the same for the batched kernel
  BandFit() {
    constexpr int kCandidates = 64;
    std::array<Eigen::Vector3d, kCandidates> pool;
    for (int k = 0; k < kCandidates; ++k) {
      // A spiral with an irrational twist (golden angle), offset so no two directions are antipodal.
      const double zc = 1 - (2 * k + 1.0) / kCandidates, r = std::sqrt(1 - zc * zc), phi = 0.3 + k * 2.399963229728653;
      pool[k] = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), zc);
    }
    // Greedy: each next direction the one whose band-3 row is farthest from the span of the rows
    // picked so far (pivoted Gram–Schmidt on the candidates' rows).
    Eigen::Matrix<double, kCandidates, 7> rows;
    for (int k = 0; k < kCandidates; ++k) {
      double b[16];
      sh_basis(3, pool[k], b);
      rows.row(k) = Eigen::Map<const Eigen::Matrix<double, 1, 7>>(b + 9);
    }
    Eigen::Matrix<double, kCandidates, 7> rest = rows;
    std::array<bool, kCandidates> used{};
    for (int pick = 0; pick < kDirs; ++pick) {
      int best = -1;
      for (int k = 0; k < kCandidates; ++k)
        if (!used[k] && (best < 0 || rest.row(k).squaredNorm() > rest.row(best).squaredNorm())) best = k;
      used[best] = true;
      dirs[pick] = pool[best];
      const Eigen::Matrix<double, 1, 7> e = rest.row(best).normalized();
      for (int k = 0; k < kCandidates; ++k) rest.row(k) -= rest.row(k).dot(e) * e;
    }
    Eigen::Matrix<double, kDirs, 5> a2;
    Eigen::Matrix<double, kDirs, 7> a3;
    fill(dirs, a2, a3);
    p2 = (a2.transpose() * a2).inverse() * a2.transpose();
    p3 = a3.inverse();
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Eigen::MatrixXd(a3)).singularValues();
    condition = sv(0) / sv(sv.size() - 1);
    for (int k = 0; k < kDirs; ++k)
      for (int a = 0; a < 3; ++a) tables.dirs[k][a] = dirs[k](a);
    for (int m = 0; m < 5; ++m)
      for (int k = 0; k < kDirs; ++k) tables.p2[m][k] = p2(m, k);
    for (int m = 0; m < 7; ++m)
      for (int k = 0; k < kDirs; ++k) tables.p3[m][k] = p3(m, k);
    for (int m = 0; m < 5; ++m) tables.c2[m] = kShC2[m];
    for (int m = 0; m < 7; ++m) tables.c3[m] = kShC3[m];
  }
  template <class D>
  static void fill(const D& dirs, Eigen::Matrix<double, kDirs, 5>& a2, Eigen::Matrix<double, kDirs, 7>& a3) {
    for (int k = 0; k < kDirs; ++k) {
      double b[16];
      sh_basis(3, dirs[k], b);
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

double sh_rotation_condition() { return band_fit().condition; }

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
  Eigen::Matrix<double, kDirs, 5> b2;
  Eigen::Matrix<double, kDirs, 7> b3;
  BandFit::fill(turned, b2, b3);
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

namespace {
// M = W B with W a rotation near M's left singular vectors (a warm start): one-sided Jacobi
// rotations Q make the rows of Q B orthogonal, so M = (W Qᵀ) (Q B), the rows' norms are the
// singular values and W Qᵀ the left singular vectors (unsorted, det +1). Relatively accurate for
// the small singular values of thin Gaussians, as the SVD; with W = polar(J)·R it converges in
// one or two sweeps for smooth edits (a sixth of JacobiSVD's time, deformbench).
void left_singular(const Eigen::Matrix3d& W, const Eigen::Matrix3d& M, Eigen::Matrix3d& U, Eigen::Vector3d& sigma) {
  Eigen::Matrix3d B = W.transpose() * M, Q = Eigen::Matrix3d::Identity();
  for (int sweep = 0; sweep < 12; ++sweep) {
    bool turned = false;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        const double alpha = B.row(p).squaredNorm(), beta = B.row(q).squaredNorm(), gamma = B.row(p).dot(B.row(q));
        if (!(std::abs(gamma) > 1e-15 * std::sqrt(alpha * beta))) continue;
        turned = true;
        const double zeta = (beta - alpha) / (2 * gamma);
        const double t = std::abs(zeta) > 1e8
                             ? 0.5 / zeta
                             : (zeta >= 0 ? 1.0 : -1.0) / (std::abs(zeta) + std::sqrt(1 + zeta * zeta));
        const double c = 1 / std::sqrt(1 + t * t), s = c * t;
        const Eigen::RowVector3d bp = B.row(p), bq = B.row(q), qp = Q.row(p), qq = Q.row(q);
        B.row(p) = c * bp - s * bq, B.row(q) = s * bp + c * bq;
        Q.row(p) = c * qp - s * qq, Q.row(q) = s * qp + c * qq;
      }
    if (!turned) break;
  }
  U = W * Q.transpose();
  for (int k = 0; k < 3; ++k) sigma(k) = B.row(k).norm();
}
}  // namespace

namespace {
// The scalar path: every case (reflections, singular J) and the kernel's lanes that did not converge.
void transport_scalar(Gaussians& g, Eigen::Index i, const Eigen::Vector3d& mu, const Eigen::Matrix3d& J) {
  Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
  q.normalize();
  const Eigen::Matrix3d R = q.toRotationMatrix();
  const Eigen::Vector3d s = g.log_scales.row(i).cast<double>().array().exp().transpose();
  const Eigen::Matrix3d JR = J * R;
  // Σ' = M Mᵀ = U Σ² Uᵀ, M = J R S: rotation U (proper), scales the singular values.
  const Eigen::Matrix3d P = polar_rotation(J);
  Eigen::Matrix3d U0;
  Eigen::Vector3d sigma0;
  left_singular(P * R, JR * s.asDiagonal(), U0, sigma0);
  // Give each new axis the slot of the old axis it came from
  // (the permutation that best aligns them) and the same orientation, so a small edit changes
  // the stored rotation and scales a little (an identity edit not at all) instead of relabelling.
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  Eigen::Matrix3d JRn;  // the old axes' new directions
  for (int k = 0; k < 3; ++k) JRn.col(k) = JR.col(k).normalized();
  int best = 0;
  double best_score = -1;
  for (int p = 0; p < 6; ++p) {
    double score = 0;
    for (int k = 0; k < 3; ++k) score += std::abs(U0.col(kPerm[p][k]).dot(JRn.col(k)));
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
      if (std::abs(U.col(k).dot(JRn.col(k))) < std::abs(U.col(weakest).dot(JRn.col(weakest)))) weakest = k;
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
  if (g.sh_degree > 0) rotate_sh(&g.sh(i, 0), g.sh_degree, sh_rotation(P, g.sh_degree));
}

detail::TransportKernel pick_kernel(SimdLevel level) {
  if (level != SimdLevel::Auto && !simd_supported(level))
    throw InvalidInput("transport: this CPU does not support the requested SIMD level");
  if (level == SimdLevel::Avx512 || (level == SimdLevel::Auto && simd_supported(SimdLevel::Avx512)))
    return detail::transport_lanes_avx512;
  if (level == SimdLevel::Avx2 || (level == SimdLevel::Auto && simd_supported(SimdLevel::Avx2)))
    return detail::transport_lanes_avx2;
  return detail::transport_lanes_sse2;
}
}  // namespace

void transport_batch(const Gaussians& from, Gaussians& g, const Eigen::Index* idx, std::size_t n,
                     const Eigen::Vector3d* mu, const Eigen::Matrix3d* J, SimdLevel level) {
  static const detail::TransportKernel widest = pick_kernel(SimdLevel::Auto);
  const detail::TransportKernel kernel = level == SimdLevel::Auto ? widest : pick_kernel(level);
  const detail::ShBandTables& tables = band_fit().tables;
  detail::TransportLanes lanes;
  lanes.sh_degree = g.sh_degree;
  for (std::size_t first = 0; first < n; first += detail::kTransportLanes) {
    lanes.n = static_cast<int>(std::min<std::size_t>(detail::kTransportLanes, n - first));
    for (int l = 0; l < lanes.n; ++l) {
      const std::size_t u = first + static_cast<std::size_t>(l);
      const Eigen::Index i = idx[u];
      for (int a = 0; a < 3; ++a) lanes.mu[a][l] = mu[u](a);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) lanes.J[3 * r + c][l] = J[u](r, c);
      lanes.mean[l] = &g.means(i, 0);
      lanes.rotation[l] = &g.rotations(i, 0);
      lanes.log_scale[l] = &g.log_scales(i, 0);
      lanes.sh[l] = g.sh.cols() ? &g.sh(i, 0) : nullptr;
      lanes.rotation_in[l] = &from.rotations(i, 0);
      lanes.log_scale_in[l] = &from.log_scales(i, 0);
      lanes.sh_in[l] = from.sh.cols() ? &from.sh(i, 0) : nullptr;
    }
    kernel(lanes, tables);
    for (int l = 0; l < lanes.n; ++l)
      if (!lanes.ok[l]) {
        const std::size_t u = first + static_cast<std::size_t>(l);
        const Eigen::Index i = idx[u];
        if (&from != &g) {  // the scalar path works in place: the Gaussian as it was first
          g.rotations.row(i) = from.rotations.row(i);
          g.log_scales.row(i) = from.log_scales.row(i);
          if (g.sh.cols()) g.sh.row(i) = from.sh.row(i);
        }
        transport_scalar(g, i, mu[u], J[u]);
      }
  }
}

void transport_batch(Gaussians& g, const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* mu,
                     const Eigen::Matrix3d* J, SimdLevel level) {
  transport_batch(g, g, idx, n, mu, J, level);
}

bool transport_gaussian(Gaussians& g, Eigen::Index i, const Eigen::Vector3d& mu, const Eigen::Matrix3d& J) {
  transport_batch(g, &i, 1, &mu, &J);
  return J.determinant() > 0;
}

}  // namespace sd
