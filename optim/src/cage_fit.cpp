#include <sd/core/error.h>
#include <sd/optim/cage_fit.h>
#include <sd/optim/costs.h>
#include <sd/optim/silhouette_fit.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>

namespace sd::optim {

Camera scaled_camera(const Camera& c, int resolution) {
  if (resolution < 8) throw InvalidInput("fit resolution " + std::to_string(resolution) + ": at least 8 pixels");
  const double s = double(resolution) / std::max(c.width, c.height);
  Camera out = c;
  out.width = std::max(1, static_cast<int>(std::lround(c.width * s)));
  out.height = std::max(1, static_cast<int>(std::lround(c.height * s)));
  const double sx = double(out.width) / c.width, sy = double(out.height) / c.height;
  out.fx = c.fx * sx, out.cx = c.cx * sx, out.fy = c.fy * sy, out.cy = c.cy * sy;
  return out;
}

std::vector<float> resample_mask(const Image& m, int width, int height) {
  if (m.empty() || m.channels < 1) throw InvalidInput("mask: empty image");
  std::vector<float> out(static_cast<std::size_t>(width) * height, 0.0f);
  // Area resampling: target pixel (x, y) covers source [x·W/w, (x+1)·W/w) × …; exact overlaps.
  const double fx = double(m.width) / width, fy = double(m.height) / height;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double x0 = x * fx, x1 = (x + 1) * fx, y0 = y * fy, y1 = (y + 1) * fy;
      double sum = 0;
      for (int sy = static_cast<int>(y0); sy < std::min(m.height, static_cast<int>(std::ceil(y1))); ++sy) {
        const double wy = std::min(y1, sy + 1.0) - std::max(y0, double(sy));
        for (int sx = static_cast<int>(x0); sx < std::min(m.width, static_cast<int>(std::ceil(x1))); ++sx) {
          const double wx = std::min(x1, sx + 1.0) - std::max(x0, double(sx));
          if (m.at(sx, sy, 0) >= 0.5f) sum += wx * wy;
        }
      }
      out[static_cast<std::size_t>(y) * width + x] = static_cast<float>(sum / (fx * fy));
    }
  return out;
}

double silhouette_iou(const std::vector<float>& alpha, const std::vector<float>& mask) {
  std::size_t both = 0, either = 0;
  for (std::size_t p = 0; p < alpha.size(); ++p) {
    const bool a = alpha[p] >= 0.5f, b = mask[p] >= 0.5f;
    both += a && b, either += a || b;
  }
  return either ? double(both) / double(either) : 1.0;
}

namespace {
class Progress final : public ceres::IterationCallback {
 public:
  Progress(const CageFitOptions& o, std::vector<double>& cost) : o_(o), cost_(cost) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    // (A rejected step reports its candidate's cost: the fit stays at the last accepted one.)
    if (s.iteration == 0 || s.step_is_successful) current_ = s.cost;
    cost_.push_back(current_);
    if (o_.progress) o_.progress(s.iteration, current_);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const CageFitOptions& o_;
  std::vector<double>& cost_;
  double current_ = 0;
};
}  // namespace

CageFitResult fit_cage_to_masks(const Gaussians& rest, const Mesh& cage, const std::vector<Camera>& cameras,
                                const std::vector<Image>& masks, const CageFitOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (cameras.empty()) throw InvalidInput("cage fit: no cameras");
  if (masks.size() != cameras.size())
    throw InvalidInput("cage fit: " + std::to_string(masks.size()) + " masks for " + std::to_string(cameras.size()) +
                       " cameras");
  if (!o.fixed.empty() && o.fixed.size() != static_cast<std::size_t>(cage.V.rows()))
    throw InvalidInput("cage fit: " + std::to_string(o.fixed.size()) + " fixed flags for " +
                       std::to_string(cage.V.rows()) + " vertices");
  if (o.iterations < 1) throw InvalidInput("cage fit: at least one iteration");
  std::vector<Camera> views;
  std::vector<std::vector<float>> target;
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    views.push_back(scaled_camera(cameras[v], o.resolution));
    target.push_back(resample_mask(masks[v], views.back().width, views.back().height));
    double inside = 0;
    for (float t : target.back()) inside += t;
    const std::string name = "mask of camera '" + cameras[v].name + "'";
    if (inside < 0.5) throw InvalidInput(name + ": empty (no pixel at or above half)");
    if (inside > target.back().size() - 0.5) throw InvalidInput(name + ": full (every pixel inside)");
  }
  SilhouetteScene scene(rest, cage, views, o.raster);
  CageFitResult r;
  std::vector<std::vector<float>> rest_alpha;
  for (std::size_t v = 0; v < views.size(); ++v) {
    rest_alpha.push_back(scene.alpha_image(cage.V, static_cast<int>(v)));
    r.iou_before.push_back(silhouette_iou(rest_alpha.back(), target[v]));
  }

  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P = cage.V;
  std::vector<Eigen::Vector4d> q(static_cast<std::size_t>(P.rows()), Eigen::Vector4d(1, 0, 0, 0));
  ceres::Problem problem;
  std::vector<double*> blocks;
  for (Eigen::Index j = 0; j < P.rows(); ++j) blocks.push_back(P.row(j).data());
  for (std::size_t v = 0; v < views.size(); ++v) {
    // The pixels that can matter: where the rest scene or the mask has anything, grown by a band
    // of resolution/8 pixels (how far the fit may move an outline); elsewhere α and the mask are
    // both 0 and their rows of the Jacobian zero, which would only cost the solver time.
    const Camera& c = views[v];
    std::vector<std::uint8_t> seed(target[v].size());
    for (std::size_t p = 0; p < seed.size(); ++p) seed[p] = rest_alpha[v][p] > 1.0f / 255.0f || target[v][p] > 0.0f;
    const int band = std::max(2, o.resolution / 8);
    std::vector<std::uint8_t> grown(seed.size(), 0);
    for (int y = 0; y < c.height; ++y)  // square dilation, rows then columns
      for (int x = 0; x < c.width; ++x) {
        bool any = false;
        for (int dx = std::max(0, x - band); dx <= std::min(c.width - 1, x + band) && !any; ++dx)
          any = seed[static_cast<std::size_t>(y) * c.width + dx];
        grown[static_cast<std::size_t>(y) * c.width + x] = any;
      }
    std::vector<std::uint32_t> pixels;
    std::vector<float> values;
    for (int y = 0; y < c.height; ++y)
      for (int x = 0; x < c.width; ++x) {
        bool any = false;
        for (int dy = std::max(0, y - band); dy <= std::min(c.height - 1, y + band) && !any; ++dy)
          any = grown[static_cast<std::size_t>(dy) * c.width + x];
        if (!any) continue;
        pixels.push_back(static_cast<std::uint32_t>(y * c.width + x));
        values.push_back(target[v][static_cast<std::size_t>(y) * c.width + x]);
      }
    r.residual_pixels += pixels.size();
    problem.AddResidualBlock(
        new SilhouetteCost(scene, static_cast<int>(v), std::move(pixels), std::move(values), 1.0, o.huber, o.sharpness),
        nullptr, blocks);
  }
  if (o.arap > 0)
    for (const ArapEdge& e : arap_edges(cage, o.weights)) {
      if (e.weight <= 0) continue;
      const Eigen::Vector3d e0 = (cage.V.row(e.i) - cage.V.row(e.j)).transpose();
      problem.AddResidualBlock(new ArapEdgeCost(e0, o.arap * e.weight), nullptr, P.row(e.i).data(), P.row(e.j).data(),
                               q[static_cast<std::size_t>(e.i)].data());
    }
  for (auto& qi : q)
    if (problem.HasParameterBlock(qi.data())) problem.SetManifold(qi.data(), new ceres::QuaternionManifold);
  for (std::size_t j = 0; j < o.fixed.size(); ++j)
    if (o.fixed[j]) problem.SetParameterBlockConstant(P.row(static_cast<Eigen::Index>(j)).data());
  ceres::Solver::Options so;
  // Dense normal equations: every residual depends on every vertex (mean value coordinates are
  // global), so the Jacobian is dense; with a few hundred vertex coordinates against tens of
  // thousands of pixels, JᵀJ (3V × 3V) and its Cholesky factor are cheaper than a QR of J, and the
  // ARAP term keeps the system well conditioned.
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = o.iterations;
  // Ceres' default first trust region (1e4) makes the first steps wild and rejected here, each
  // rejection a full evaluation of every view; a smaller one starts closer to a damped step.
  so.initial_trust_region_radius = 1e2;
  so.function_tolerance = 1e-10, so.gradient_tolerance = 1e-12, so.parameter_tolerance = 1e-10;
  so.logging_type = ceres::SILENT;
  Progress cb(o, r.cost);
  so.callbacks.push_back(&cb);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  r.fitted = cage;
  r.fitted.V = P;
  r.iterations = static_cast<int>(summary.iterations.size()) - 1;
  r.termination = std::string(ceres::TerminationTypeToString(summary.termination_type)) + ": " + summary.message;
  for (std::size_t v = 0; v < views.size(); ++v)
    r.iou_after.push_back(silhouette_iou(scene.alpha_image(r.fitted.V, static_cast<int>(v)), target[v]));
  r.arap_energy = arap_energy(cage, r.fitted, arap_edges(cage, EdgeWeights::Uniform));
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace sd::optim
