#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/coords/transfer.h>
#include <sd/core/error.h>

#include <Eigen/Cholesky>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <optional>
#include <string>

namespace sd {

namespace {

// The coordinates of rows [begin, end) of `points` into rows of `W` (end − begin) × #V.
class Coordinates {
 public:
  Coordinates(const Mesh& cage, TransferCoords coords) : coords_(coords) {
    if (coords == TransferCoords::Mvc) mvc_.emplace(cage, "cage");
    else green_.emplace(cage, "cage");
  }
  Eigen::Index vertices() const { return mvc_ ? mvc_->vertices() : green_->vertices(); }
  void fill(const Eigen::MatrixX3d& points, Eigen::Index begin, Eigen::Index end, Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& W) const {
    W.resize(end - begin, vertices());
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(begin, end, 64), [&](const tbb::blocked_range<Eigen::Index>& r) {
      MvcEvaluator::Scratch ms;
      GreenEvaluator::Scratch gs;
      std::vector<double> psi(green_ ? static_cast<std::size_t>(green_->faces()) : 0);
      for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
        double* w = W.row(i - begin).data();
        const Eigen::Vector3d x = points.row(i).transpose();
        if (mvc_) mvc_->evaluate(x, w, nullptr, ms);
        else green_->evaluate(x, w, psi.data(), gs);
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

Eigen::MatrixXd transfer_to_points(const Mesh& cage, const Eigen::MatrixXd& signal, const Eigen::MatrixX3d& points, TransferCoords coords) {
  if (signal.rows() != cage.V.rows())
    throw InvalidInput("the signal has " + std::to_string(signal.rows()) + " rows, the cage " + std::to_string(cage.V.rows()) + " vertices");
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

std::vector<int> transfer_labels(const Mesh& cage, const std::vector<int>& labels, int classes, const Eigen::MatrixX3d& points,
                                 TransferCoords coords) {
  if (classes < 1) throw InvalidInput("labels need at least one class");
  if (static_cast<Eigen::Index>(labels.size()) != cage.V.rows())
    throw InvalidInput(std::to_string(labels.size()) + " labels for a cage of " + std::to_string(cage.V.rows()) + " vertices");
  Eigen::MatrixXd onehot = Eigen::MatrixXd::Zero(cage.V.rows(), classes);
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= classes)
      throw InvalidInput("label " + std::to_string(labels[i]) + " of cage vertex " + std::to_string(i) + " is outside 0.." + std::to_string(classes - 1));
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

Eigen::MatrixXd pool_to_cage(const Mesh& cage, const Eigen::MatrixX3d& points, const Eigen::MatrixXd& values, double smoothness,
                             TransferCoords coords) {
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
  if (ldlt.info() != Eigen::Success) throw InvalidInput("pooling onto the cage failed: the points do not determine its vertices (raise the smoothness)");
  return ldlt.solve(CtS);
}

}  // namespace sd
