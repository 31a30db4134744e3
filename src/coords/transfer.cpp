#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/coords/transfer.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

namespace sd {

namespace {

// The coordinates of rows [begin, end) of `points` into rows of `W` (end − begin) × #V.
class Coordinates {
 public:
  Coordinates(const Mesh& cage, TransferCoords coords) : coords_(coords) {
    if (coords == TransferCoords::Mvc)
      mvc_.emplace(cage, "cage");
    else
      green_.emplace(cage, "cage");
  }
  Eigen::Index vertices() const { return mvc_ ? mvc_->vertices() : green_->vertices(); }
  void fill(const Eigen::MatrixX3d& points, Eigen::Index begin, Eigen::Index end,
            Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& W) const {
    W.resize(end - begin, vertices());
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(begin, end, 64), [&](const tbb::blocked_range<Eigen::Index>& r) {
      MvcEvaluator::Scratch ms;
      GreenEvaluator::Scratch gs;
      std::vector<double> psi(green_ ? static_cast<std::size_t>(green_->faces()) : 0);
      for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
        double* w = W.row(i - begin).data();
        const Eigen::Vector3d x = points.row(i).transpose();
        if (mvc_)
          mvc_->evaluate(x, w, nullptr, ms);
        else
          green_->evaluate(x, w, psi.data(), gs);
      }
    });
  }

 private:
  TransferCoords coords_;
  std::optional<MvcEvaluator> mvc_;
  std::optional<GreenEvaluator> green_;
};

constexpr Eigen::Index kBlock = 2048;  // points per block of coordinates held at once

}  // namespace

Eigen::MatrixXd transfer_to_points(const Mesh& cage, const Eigen::MatrixXd& signal, const Eigen::MatrixX3d& points,
                                   TransferCoords coords) {
  if (signal.rows() != cage.V.rows())
    throw InvalidInput("the signal has " + std::to_string(signal.rows()) + " rows, the cage " +
                       std::to_string(cage.V.rows()) + " vertices");
  const Coordinates c(cage, coords);
  Eigen::MatrixXd out(points.rows(), signal.cols());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> W;
  for (Eigen::Index b = 0; b < points.rows(); b += kBlock) {
    const Eigen::Index e = std::min(points.rows(), b + kBlock);
    c.fill(points, b, e, W);
    out.middleRows(b, e - b).noalias() = W * signal;
  }
  return out;
}

std::vector<int> transfer_labels(const Mesh& cage, const std::vector<int>& labels, int classes,
                                 const Eigen::MatrixX3d& points, TransferCoords coords) {
  if (classes < 1) throw InvalidInput("labels need at least one class");
  if (static_cast<Eigen::Index>(labels.size()) != cage.V.rows())
    throw InvalidInput(std::to_string(labels.size()) + " labels for a cage of " + std::to_string(cage.V.rows()) +
                       " vertices");
  Eigen::MatrixXd onehot = Eigen::MatrixXd::Zero(cage.V.rows(), classes);
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= classes)
      throw InvalidInput("label " + std::to_string(labels[i]) + " of cage vertex " + std::to_string(i) +
                         " is outside 0.." + std::to_string(classes - 1));
    onehot(static_cast<Eigen::Index>(i), labels[i]) = 1.0;
  }
  const Eigen::MatrixXd p = transfer_to_points(cage, onehot, points, coords);
  std::vector<int> out(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    Eigen::Index best = 0;
    p.row(i).maxCoeff(&best);
    out[static_cast<std::size_t>(i)] = static_cast<int>(best);
  }
  return out;
}

Eigen::MatrixXd pool_to_cage(const Mesh& cage, const Eigen::MatrixX3d& points, const Eigen::MatrixXd& values,
                             double smoothness, TransferCoords coords) {
  if (values.rows() != points.rows())
    throw InvalidInput(std::to_string(values.rows()) + " values for " + std::to_string(points.rows()) + " points");
  if (!(smoothness >= 0)) throw InvalidInput("the smoothness weight must be zero or positive");
  const Coordinates c(cage, coords);
  const Eigen::Index n = c.vertices();
  Eigen::MatrixXd CtC = Eigen::MatrixXd::Zero(n, n), CtS = Eigen::MatrixXd::Zero(n, values.cols());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> W;
  for (Eigen::Index b = 0; b < points.rows(); b += kBlock) {
    const Eigen::Index e = std::min(points.rows(), b + kBlock);
    c.fill(points, b, e, W);
    CtC.selfadjointView<Eigen::Lower>().rankUpdate(W.transpose());
    CtS.noalias() += W.transpose() * values.middleRows(b, e - b);
  }
  CtC = CtC.selfadjointView<Eigen::Lower>();
  // The uniform graph Laplacian of the cage's edges.
  Eigen::MatrixXd L = Eigen::MatrixXd::Zero(n, n);
  for (const auto& [a, b2] : mesh_edges(cage)) {
    L(a, a) += 1, L(b2, b2) += 1, L(a, b2) -= 1, L(b2, a) -= 1;
  }
  const Eigen::MatrixXd LtL = L.transpose() * L;
  const double scale = LtL.trace() > 0 ? CtC.trace() / LtL.trace() : 0.0;
  const Eigen::MatrixXd A = CtC + smoothness * scale * LtL;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
  if (ldlt.info() != Eigen::Success)
    throw InvalidInput("pooling onto the cage failed: the points do not determine its vertices (raise the smoothness)");
  return ldlt.solve(CtS);
}

Eigen::VectorXd harmonic_field(const Mesh& mesh, const std::vector<int>& fixed, const std::vector<double>& values) {
  const Eigen::Index n = mesh.V.rows();
  if (fixed.empty()) throw InvalidInput("a harmonic field needs at least one fixed vertex");
  if (fixed.size() != values.size())
    throw InvalidInput(std::to_string(fixed.size()) + " fixed vertices but " + std::to_string(values.size()) +
                       " values");
  std::vector<Eigen::Index> slot(static_cast<std::size_t>(n), -1);  // free vertex → unknown, −1 fixed
  Eigen::VectorXd f = Eigen::VectorXd::Zero(n);
  std::vector<char> is_fixed(static_cast<std::size_t>(n), 0);
  for (std::size_t k = 0; k < fixed.size(); ++k) {
    if (fixed[k] < 0 || fixed[k] >= n)
      throw InvalidInput("fixed vertex " + std::to_string(fixed[k]) + " is not in the mesh");
    if (!std::isfinite(values[k]))
      throw InvalidInput("the value of fixed vertex " + std::to_string(fixed[k]) + " is not finite");
    is_fixed[static_cast<std::size_t>(fixed[k])] = 1;
    f(fixed[k]) = values[k];
  }
  Eigen::Index unknowns = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (!is_fixed[static_cast<std::size_t>(i)]) slot[static_cast<std::size_t>(i)] = unknowns++;
  if (unknowns == 0) return f;
  // Cotangent weights, accumulated per face: the angle at corner k weighs the opposite edge.
  std::vector<Eigen::Triplet<double>> t;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(unknowns);
  std::vector<char> touched(static_cast<std::size_t>(n), 0);
  for (Eigen::Index fi = 0; fi < mesh.F.rows(); ++fi)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.F(fi, k), i = mesh.F(fi, (k + 1) % 3), j = mesh.F(fi, (k + 2) % 3);
      const Eigen::Vector3d u = mesh.V.row(i) - mesh.V.row(a), v = mesh.V.row(j) - mesh.V.row(a);
      const double cr = u.cross(v).norm();
      if (!(cr > 0)) continue;  // a degenerate face adds nothing
      const double w = 0.5 * u.dot(v) / cr;
      touched[static_cast<std::size_t>(i)] = touched[static_cast<std::size_t>(j)] = 1;
      // w (f_i − f_j)² in the Dirichlet energy: rows of the free vertices.
      for (const auto& [p, q] : {std::pair{i, j}, std::pair{j, i}}) {
        const Eigen::Index sp = slot[static_cast<std::size_t>(p)];
        if (sp < 0) continue;
        t.emplace_back(sp, sp, w);
        const Eigen::Index sq = slot[static_cast<std::size_t>(q)];
        if (sq >= 0)
          t.emplace_back(sp, sq, -w);
        else
          rhs(sp) += w * f(q);
      }
    }
  for (Eigen::Index i = 0; i < n; ++i)
    if (slot[static_cast<std::size_t>(i)] >= 0 && !touched[static_cast<std::size_t>(i)])
      throw InvalidInput("vertex " + std::to_string(i) + " is on no face: the harmonic field is not determined there");
  Eigen::SparseMatrix<double> A(unknowns, unknowns);
  A.setFromTriplets(t.begin(), t.end());
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success)
    throw InvalidInput("the harmonic field is not determined: a part of the mesh holds no fixed vertex");
  const Eigen::VectorXd x = solver.solve(rhs);
  // A component without a fixed vertex makes A singular; LDLT may still "succeed" with a pivot at
  // rounding level.
  if (solver.info() != Eigen::Success || !x.allFinite() ||
      !(solver.vectorD().minCoeff() > 1e-12 * solver.vectorD().cwiseAbs().maxCoeff()))
    throw InvalidInput("the harmonic field is not determined: a part of the mesh holds no fixed vertex");
  for (Eigen::Index i = 0; i < n; ++i)
    if (slot[static_cast<std::size_t>(i)] >= 0) f(i) = x(slot[static_cast<std::size_t>(i)]);
  return f;
}

Eigen::VectorXd harmonic_height(const Mesh& mesh, const Eigen::Vector3d& axis) {
  if (mesh.V.rows() < 2 || mesh.F.rows() == 0) throw InvalidInput("a harmonic height needs a mesh with faces");
  if (!(axis.norm() > 0) || !axis.allFinite()) throw InvalidInput("the harmonic height's axis is zero");
  const Eigen::VectorXd h = mesh.V * axis.normalized();
  std::vector<char> used(static_cast<std::size_t>(mesh.V.rows()), 0);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(mesh.F(f, k))] = 1;
  double hmin = std::numeric_limits<double>::infinity(), hmax = -hmin;
  for (Eigen::Index v = 0; v < h.size(); ++v)
    if (used[static_cast<std::size_t>(v)]) hmin = std::min(hmin, h(v)), hmax = std::max(hmax, h(v));
  if (!(hmax > hmin)) throw InvalidInput("the mesh is flat along the harmonic height's axis");
  // Each component's lowest and highest vertex fixed at their normalized heights (0 and 1 for a
  // mesh of one component); vertices on no face keep their normalized height.
  std::vector<int> comp;
  const int nc = vertex_components(mesh, comp);
  std::vector<Eigen::Index> lo(static_cast<std::size_t>(nc), -1), hi(static_cast<std::size_t>(nc), -1);
  for (Eigen::Index v = 0; v < h.size(); ++v) {
    const auto c = static_cast<std::size_t>(comp[static_cast<std::size_t>(v)]);
    if (lo[c] < 0 || h(v) < h(lo[c])) lo[c] = v;
    if (hi[c] < 0 || h(v) > h(hi[c])) hi[c] = v;
  }
  std::vector<int> fixed;
  std::vector<double> values;
  auto fix = [&](Eigen::Index v) {
    fixed.push_back(static_cast<int>(v));
    values.push_back(std::clamp((h(v) - hmin) / (hmax - hmin), 0.0, 1.0));
  };
  // Also every vertex in the lowest and highest 2 % of the range (both feet of a figure, not only
  // the lower one, start at the bottom).
  std::vector<char> fixed_already(static_cast<std::size_t>(h.size()), 0);
  for (Eigen::Index v = 0; v < h.size(); ++v) {
    const double t = (h(v) - hmin) / (hmax - hmin);
    if (used[static_cast<std::size_t>(v)] && (t <= 0.02 || t >= 0.98))
      fix(v), fixed_already[static_cast<std::size_t>(v)] = 1;
  }
  for (int c = 0; c < nc; ++c)
    for (const Eigen::Index v : {lo[static_cast<std::size_t>(c)], hi[static_cast<std::size_t>(c)]})
      if (!fixed_already[static_cast<std::size_t>(v)]) fix(v), fixed_already[static_cast<std::size_t>(v)] = 1;
  return harmonic_field(mesh, fixed, values).cwiseMax(0.0).cwiseMin(1.0);
}

std::vector<int> field_bands(const Eigen::VectorXd& field, int bands) {
  if (bands < 1) throw InvalidInput("at least one band is needed");
  std::vector<int> out(static_cast<std::size_t>(field.size()));
  for (Eigen::Index i = 0; i < field.size(); ++i) {
    const double v = std::clamp(field(i), 0.0, 1.0);
    out[static_cast<std::size_t>(i)] = std::min(bands - 1, static_cast<int>(std::floor(bands * v)));
  }
  return out;
}

}  // namespace sd
