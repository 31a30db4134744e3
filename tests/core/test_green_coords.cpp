// Green coordinates: linear reproduction, the integrals against quadrature, similarity edits.
#include <sd/core/cage/simplify.h>
#include <sd/core/coords/green.h>
#include <sd/core/error.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/winding.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

using namespace sd;

namespace {
std::vector<std::pair<const char*, Mesh>> cages() {
  std::vector<std::pair<const char*, Mesh>> out;
  out.emplace_back("sphere", mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                           Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.3));
  const Mesh torus =
      mesh_implicit([](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.z()) - 0.6, p.y()) - 0.25; },
                    Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.06);
  CageOptions o;
  o.target_vertices = 64;
  out.emplace_back("torus cage", simplify_envelope(torus, o).cage);
  return out;
}
std::vector<Eigen::Vector3d> interior(const Mesh& cage, int n, Rng& rng) {
  const Eigen::Vector3d lo = cage.V.colwise().minCoeff(), hi = cage.V.colwise().maxCoeff();
  std::vector<Eigen::Vector3d> pts;
  while (static_cast<int>(pts.size()) < n) {
    const Eigen::Vector3d p(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()), rng.uniform(lo.z(), hi.z()));
    if (winding_number(cage, p) > 0.5) pts.push_back(p);
  }
  return pts;
}
}  // namespace

TEST_CASE("Green coordinates reproduce the identity inside and sum to the winding number", "[core][green]") {
  Rng rng(31);
  for (const auto& [name, cage] : cages()) {
    INFO(name);
    const GreenEvaluator ge(cage);
    const Eigen::MatrixX3d N = GreenEvaluator::normals(cage);
    GreenEvaluator::Scratch s;
    Eigen::VectorXd phi(cage.V.rows()), psi(cage.F.rows());
    double worst = 0;
    for (const Eigen::Vector3d& x : interior(cage, 200, rng)) {
      const double total = ge.evaluate(x, phi.data(), psi.data(), s);
      CHECK(total == Approx(1).margin(1e-12));
      CHECK(phi.sum() == Approx(1).margin(1e-12));
      CHECK(psi.minCoeff() > 0);  // ∫ 1/(4πr) over each face
      worst = std::max(worst, (cage.V.transpose() * phi + N.transpose() * psi - x).norm());
    }
    INFO("worst linear-precision error " << worst);
    CHECK(worst < 1e-9 * ge.scale());
    // Outside, the coordinates sum to 0.
    const Eigen::Vector3d far(3, 0.5, -2);
    CHECK(ge.evaluate(far, phi.data(), psi.data(), s) == Approx(0).margin(1e-12));
  }
}

TEST_CASE("Green coordinates equal their defining integrals (quadrature)", "[core][green]") {
  const Mesh cage = cages()[0].second;
  const GreenEvaluator ge(cage);
  const Eigen::MatrixX3d N = GreenEvaluator::normals(cage);
  GreenEvaluator::Scratch s;
  Eigen::VectorXd phi(cage.V.rows()), psi(cage.F.rows());
  const Eigen::Vector3d x(0.12, -0.2, 0.31);
  ge.evaluate(x, phi.data(), psi.data(), s);
  // φ_i = Σ_{t ∋ i} ∫_t Γ_i (ξ − x)·n / (4π r³), ψ_j = ∫_{t_j} 1 / (4π r): midpoint rule on an
  // M×M subdivision of every face (both orientations of the small triangles).
  const int M = 120;
  Eigen::VectorXd qphi = Eigen::VectorXd::Zero(cage.V.rows()), qpsi(cage.F.rows());
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
    const Eigen::Vector3d a = cage.V.row(cage.F(f, 0)), b = cage.V.row(cage.F(f, 1)), c = cage.V.row(cage.F(f, 2));
    const double dA = 0.5 * (b - a).cross(c - a).norm() / (M * M);
    const Eigen::Vector3d n = N.row(f).transpose();
    double sp = 0, s0 = 0, s1 = 0, s2 = 0;
    auto sample = [&](double u, double v) {
      const Eigen::Vector3d xi = a + u * (b - a) + v * (c - a), d = xi - x;
      const double r = d.norm(), k = d.dot(n) / (4 * M_PI * r * r * r);
      sp += 1 / (4 * M_PI * r);
      s0 += (1 - u - v) * k, s1 += u * k, s2 += v * k;
    };
    for (int i = 0; i < M; ++i)
      for (int j = 0; i + j < M; ++j) {
        sample((i + 1.0 / 3) / M, (j + 1.0 / 3) / M);
        if (i + j < M - 1) sample((i + 2.0 / 3) / M, (j + 2.0 / 3) / M);
      }
    qpsi(f) = sp * dA;
    qphi(cage.F(f, 0)) += s0 * dA, qphi(cage.F(f, 1)) += s1 * dA, qphi(cage.F(f, 2)) += s2 * dA;
  }
  INFO("max |ψ − quadrature| " << (psi - qpsi).cwiseAbs().maxCoeff() << ", max |φ − quadrature| "
                               << (phi - qphi).cwiseAbs().maxCoeff());
  CHECK((psi - qpsi).cwiseAbs().maxCoeff() < 1e-5 * psi.cwiseAbs().maxCoeff());
  CHECK((phi - qphi).cwiseAbs().maxCoeff() < 1e-5 * phi.cwiseAbs().maxCoeff());
}

TEST_CASE("Green coordinates with stretch factors reproduce similarities", "[core][green]") {
  Rng rng(32);
  for (const auto& [name, cage] : cages()) {
    INFO(name);
    const GreenEvaluator ge(cage);
    const double lambda = 1.7;
    const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.3, -1, 0.4).normalized()).toRotationMatrix();
    const Eigen::Vector3d t(0.4, 1.5, -0.3);
    Mesh target = cage;
    target.V = ((lambda * cage.V * Q.transpose()).rowwise() + t.transpose());
    const Eigen::VectorXd sj = GreenEvaluator::stretch(cage, target);
    CHECK((sj.array() - lambda).abs().maxCoeff() < 1e-12);
    CHECK((GreenEvaluator::stretch(cage, cage).array() - 1).abs().maxCoeff() < 1e-12);
    const Eigen::MatrixX3d Nt = GreenEvaluator::normals(target);
    GreenEvaluator::Scratch s;
    Eigen::VectorXd phi(cage.V.rows()), psi(cage.F.rows());
    for (const Eigen::Vector3d& x : interior(cage, 50, rng)) {
      ge.evaluate(x, phi.data(), psi.data(), s);
      const Eigen::Vector3d y = target.V.transpose() * phi + Nt.transpose() * (psi.array() * sj.array()).matrix();
      CHECK((y - (lambda * Q * x + t)).norm() < 1e-9 * ge.scale());
    }
  }
}
