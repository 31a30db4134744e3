#include "independent_render.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace sd::test {

double sh_basis(int k, double x, double y, double z) {
  const double pi = M_PI;
  switch (k) {
    case 0:
      return 0.5 * std::sqrt(1.0 / pi);
    case 1:
      return -std::sqrt(3.0 / (4 * pi)) * y;
    case 2:
      return std::sqrt(3.0 / (4 * pi)) * z;
    case 3:
      return -std::sqrt(3.0 / (4 * pi)) * x;
    case 4:
      return 0.5 * std::sqrt(15.0 / pi) * x * y;
    case 5:
      return -0.5 * std::sqrt(15.0 / pi) * y * z;
    case 6:
      return 0.25 * std::sqrt(5.0 / pi) * (3 * z * z - 1);
    case 7:
      return -0.5 * std::sqrt(15.0 / pi) * x * z;
    case 8:
      return 0.25 * std::sqrt(15.0 / pi) * (x * x - y * y);
    case 9:
      return -0.25 * std::sqrt(35.0 / (2 * pi)) * y * (3 * x * x - y * y);
    case 10:
      return 0.5 * std::sqrt(105.0 / pi) * x * y * z;
    case 11:
      return -0.25 * std::sqrt(21.0 / (2 * pi)) * y * (5 * z * z - 1);
    case 12:
      return 0.25 * std::sqrt(7.0 / pi) * z * (5 * z * z - 3);
    case 13:
      return -0.25 * std::sqrt(21.0 / (2 * pi)) * x * (5 * z * z - 1);
    case 14:
      return 0.25 * std::sqrt(105.0 / pi) * z * (x * x - y * y);
    case 15:
      return -0.25 * std::sqrt(35.0 / (2 * pi)) * x * (x * x - 3 * y * y);
  }
  return 0;
}

namespace {
struct Proj {
  double depth;
  Eigen::Vector2d mean;
  Eigen::Matrix2d conic;
  double opacity;
  Eigen::Vector3d colour;
  int x0, y0, x1, y1;  // tile rectangle [x0, x1) × [y0, y1)
};
}  // namespace

std::vector<double> independent_render(const Gaussians& g, const Camera& cam, const double background[3]) {
  const int W = cam.width, H = cam.height, tiles_x = (W + 15) / 16, tiles_y = (H + 15) / 16;
  const int K = g.sh_coeffs();
  std::vector<Proj> ps;
  std::vector<std::size_t> index;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const Eigen::Vector3d pw = g.means.row(i).cast<double>().transpose();
    const Eigen::Vector3d pv = cam.R * pw + cam.t;
    if (pv.z() <= 0.2) continue;
    const Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
    const Eigen::Matrix3d Rq = q.normalized().toRotationMatrix();
    const Eigen::Vector3d s = g.log_scales.row(i).cast<double>().array().exp().matrix().transpose();
    const Eigen::Matrix3d Sigma = Rq * s.cwiseAbs2().asDiagonal() * Rq.transpose();
    const double limx_pos = 1.3 * (W - cam.cx) / cam.fx, limx_neg = 1.3 * cam.cx / cam.fx;
    const double limy_pos = 1.3 * (H - cam.cy) / cam.fy, limy_neg = 1.3 * cam.cy / cam.fy;
    const double tx = std::clamp(pv.x() / pv.z(), -limx_neg, limx_pos) * pv.z();
    const double ty = std::clamp(pv.y() / pv.z(), -limy_neg, limy_pos) * pv.z();
    Eigen::Matrix<double, 2, 3> J;
    J << cam.fx / pv.z(), 0, -cam.fx * tx / (pv.z() * pv.z()), 0, cam.fy / pv.z(), -cam.fy * ty / (pv.z() * pv.z());
    Eigen::Matrix2d S2 = J * cam.R * Sigma * cam.R.transpose() * J.transpose();
    S2(0, 0) += 0.3;
    S2(1, 1) += 0.3;
    const double det = S2.determinant();
    if (det == 0) continue;
    Proj p;
    p.depth = pv.z();
    p.conic = S2.inverse();
    p.opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(g.opacity_logits(i))));
    const double mid = 0.5 * (S2(0, 0) + S2(1, 1));
    const double radius = std::ceil(3.0 * std::sqrt(mid + std::sqrt(std::max(0.1, mid * mid - det))));
    p.mean = Eigen::Vector2d(cam.fx * pv.x() / pv.z() + cam.cx - 0.5, cam.fy * pv.y() / pv.z() + cam.cy - 0.5);
    auto clampi = [](int v, int hi) { return std::min(hi, std::max(0, v)); };
    p.x0 = clampi(static_cast<int>((p.mean.x() - radius) / 16), tiles_x);
    p.y0 = clampi(static_cast<int>((p.mean.y() - radius) / 16), tiles_y);
    p.x1 = clampi(static_cast<int>((p.mean.x() + radius + 15) / 16), tiles_x);
    p.y1 = clampi(static_cast<int>((p.mean.y() + radius + 15) / 16), tiles_y);
    if ((p.x1 - p.x0) * (p.y1 - p.y0) == 0) continue;
    const Eigen::Vector3d dir = (pw - cam.centre()).normalized();
    for (int c = 0; c < 3; ++c) {
      double v = 0.5;
      for (int k = 0; k < K; ++k) v += sh_basis(k, dir.x(), dir.y(), dir.z()) * g.sh(i, 3 * k + c);
      p.colour(c) = std::max(v, 0.0);
    }
    ps.push_back(p);
  }
  std::vector<std::size_t> order(ps.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return ps[a].depth < ps[b].depth; });
  std::vector<double> img(static_cast<std::size_t>(W) * H * 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      double T = 1, C[3] = {0, 0, 0};
      for (std::size_t k : order) {
        const Proj& p = ps[k];
        if (x / 16 < p.x0 || x / 16 >= p.x1 || y / 16 < p.y0 || y / 16 >= p.y1) continue;
        const Eigen::Vector2d d = p.mean - Eigen::Vector2d(x, y);
        const double power = -0.5 * d.dot(p.conic * d);
        if (power > 0) continue;
        const double alpha = std::min(0.99, p.opacity * std::exp(power));
        if (alpha < 1.0 / 255) continue;
        if (T * (1 - alpha) < 1e-4) break;
        for (int c = 0; c < 3; ++c) C[c] += p.colour(c) * alpha * T;
        T *= 1 - alpha;
      }
      for (int c = 0; c < 3; ++c) img[3 * (static_cast<std::size_t>(y) * W + x) + c] = C[c] + T * background[c];
    }
  return img;
}

}  // namespace sd::test
