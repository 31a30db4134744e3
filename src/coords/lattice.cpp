#include <sd/core/coords/lattice.h>
#include <sd/core/error.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

namespace sd {

namespace {

// Bernstein polynomials B_i^m(s), i = 0..m, and their derivatives, by de Casteljau's recurrence.
void bernstein(int m, double s, double* b, double* db) {
  // Degree m − 1 first (for the derivative), then one more step to degree m.
  std::array<double, 257> lower{};
  lower[0] = 1.0;
  for (int d = 1; d < m; ++d) {
    for (int i = d; i > 0; --i) lower[i] = (1 - s) * lower[i] + s * lower[i - 1];
    lower[0] *= 1 - s;
  }
  for (int i = 0; i <= m; ++i) {
    const double a = i < m ? lower[i] : 0.0, c = i > 0 ? lower[i - 1] : 0.0;
    b[i] = (1 - s) * a + s * c;
    db[i] = m * (c - a);
  }
}

}  // namespace

Eigen::MatrixX3d Lattice::rest_nodes() const {
  Eigen::MatrixX3d P(nodes(), 3);
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const Eigen::Vector3d t(double(i) / (n.x() - 1), double(j) / (n.y() - 1), double(k) / (n.z() - 1));
        P.row(index(i, j, k)) = (lo.array() + t.array() * (hi - lo).array()).matrix().transpose();
      }
  return P;
}

void check_lattice(const Lattice& L, const char* what) {
  for (int a = 0; a < 3; ++a)
    if (L.n(a) < 2 || L.n(a) > 256)
      throw InvalidInput(std::string(what) + ": a lattice needs 2 to 256 nodes per axis, not " +
                         std::to_string(L.n(a)));
  if (!L.lo.allFinite() || !L.hi.allFinite() || !(L.lo.array() < L.hi.array()).all())
    throw InvalidInput(std::string(what) + ": the lattice box needs x0 < x1, y0 < y1, z0 < z1");
}

void lattice_map(const Lattice& L, const Eigen::MatrixX3d& P, LatticeBasis basis, const Eigen::Vector3d& x,
                 Eigen::Vector3d& y, Eigen::Matrix3d& J) {
  const Eigen::Vector3d ext = L.hi - L.lo;
  const Eigen::Vector3d s = ((x - L.lo).array() / ext.array()).cwiseMax(0.0).cwiseMin(1.0);
  Eigen::Matrix3d dyds = Eigen::Matrix3d::Zero();  // columns: ∂f/∂s_a
  y.setZero();
  if (basis == LatticeBasis::Trilinear) {
    int c[3];
    double t[3];
    for (int a = 0; a < 3; ++a) {
      const double u = s(a) * (L.n(a) - 1);
      c[a] = std::min(static_cast<int>(std::floor(u)), L.n(a) - 2);
      t[a] = u - c[a];
    }
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const double wx = dx ? t[0] : 1 - t[0], wy = dy ? t[1] : 1 - t[1], wz = dz ? t[2] : 1 - t[2];
          const double gx = dx ? 1 : -1, gy = dy ? 1 : -1, gz = dz ? 1 : -1;
          const Eigen::Vector3d p = P.row(L.index(c[0] + dx, c[1] + dy, c[2] + dz)).transpose();
          y += wx * wy * wz * p;
          dyds.col(0) += gx * wy * wz * (L.n(0) - 1) * p;
          dyds.col(1) += wx * gy * wz * (L.n(1) - 1) * p;
          dyds.col(2) += wx * wy * gz * (L.n(2) - 1) * p;
        }
  } else {
    std::array<double, 257> bx, dbx, by, dby, bz, dbz;
    bernstein(L.n(0) - 1, s(0), bx.data(), dbx.data());
    bernstein(L.n(1) - 1, s(1), by.data(), dby.data());
    bernstein(L.n(2) - 1, s(2), bz.data(), dbz.data());
    for (int k = 0; k < L.n(2); ++k) {
      Eigen::Vector3d yk = Eigen::Vector3d::Zero(), xk = Eigen::Vector3d::Zero(), vk = Eigen::Vector3d::Zero();
      for (int j = 0; j < L.n(1); ++j) {
        // Contract over i first: Σ_i B_i P, Σ_i B'_i P.
        Eigen::Vector3d a = Eigen::Vector3d::Zero(), da = Eigen::Vector3d::Zero();
        const Eigen::Index row = L.index(0, j, k);
        for (int i = 0; i < L.n(0); ++i) {
          const Eigen::Vector3d p = P.row(row + i).transpose();
          a += bx[i] * p;
          da += dbx[i] * p;
        }
        yk += by[j] * a;
        xk += by[j] * da;
        vk += dby[j] * a;
      }
      y += bz[k] * yk;
      dyds.col(0) += bz[k] * xk;
      dyds.col(1) += bz[k] * vk;
      dyds.col(2) += dbz[k] * yk;
    }
  }
  J = dyds * ext.cwiseInverse().asDiagonal();
}

}  // namespace sd
