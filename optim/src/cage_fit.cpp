#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/optim/boundary.h>
#include <sd/optim/cage_fit.h>
#include <sd/optim/silhouette_fit.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <tuple>

#include "costs.h"

namespace sd {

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
  Progress(const CageFitOptions& o, const CageFitProgress& at, std::vector<double>& cost)
      : o_(o), at_(at), cost_(cost) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    // (A rejected step reports its candidate's cost: the fit stays at the last accepted one.)
    if (s.iteration == 0 || s.step_is_successful) current_ = s.cost;
    cost_.push_back(current_);
    if (o_.progress) {
      at_.iteration = s.iteration, at_.cost = current_;
      o_.progress(at_);
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const CageFitOptions& o_;
  CageFitProgress at_;
  std::vector<double>& cost_;
  double current_ = 0;
};

// The pixels of one view that can matter: where the render and the mask disagree (α and M on
// either side of ½), and within `band` pixels of either outline, where α's soft edge and the
// mask's outline meet. Elsewhere both are saturated alike, the residual is about zero and so is its
// row of the Jacobian (it would only cost the solver time); the level's next round picks again.
std::vector<std::uint32_t> band_pixels(const DistanceField& render, const DistanceField& mask, double band) {
  std::vector<std::uint32_t> pixels;
  for (int y = 0; y < render.height; ++y)
    for (int x = 0; x < render.width; ++x) {
      const double a = render.at(x, y), m = mask.at(x, y);
      if ((a < 0) != (m < 0) || std::abs(a) <= band || std::abs(m) <= band)
        pixels.push_back(static_cast<std::uint32_t>(y * render.width + x));
    }
  return pixels;
}

// The masks at one resolution, each checked for an empty or full view.
std::vector<std::vector<float>> level_masks(const std::vector<Camera>& views, const std::vector<Camera>& cameras,
                                            const std::vector<Image>& masks) {
  std::vector<std::vector<float>> out;
  for (std::size_t v = 0; v < views.size(); ++v) {
    out.push_back(resample_mask(masks[v], views[v].width, views[v].height));
    double inside = 0;
    for (float t : out.back()) inside += t;
    const std::string name = "mask of camera '" + cameras[v].name + "'";
    if (inside < 0.5) throw InvalidInput(name + ": empty (no pixel at or above half)");
    if (inside > out.back().size() - 0.5) throw InvalidInput(name + ": full (every pixel inside)");
  }
  return out;
}
}  // namespace

namespace {
using VertexRows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// The terms on the cage alone: ARAP per edge (with its rotation q), the Laplacian of the
// displacement, and for a single sketch the move along the view axis.
void add_regularisers(ceres::Problem& problem, VertexRows& P, std::vector<Eigen::Vector4d>& q, const Mesh& cage,
                      const std::vector<ArapEdge>& edges, const std::vector<std::vector<int>>& neighbours,
                      const std::vector<Camera>& views, double diag, const CageFitOptions& o) {
  for (const ArapEdge& e : edges) {
    if (e.weight <= 0) continue;
    const Eigen::Vector3d e0 = (cage.V.row(e.i) - cage.V.row(e.j)).transpose();
    problem.AddResidualBlock(new ArapEdgeCost(e0, o.arap * e.weight), nullptr, P.row(e.i).data(), P.row(e.j).data(),
                             q[static_cast<std::size_t>(e.i)].data());
  }
  for (std::size_t j = 0; j < neighbours.size(); ++j) {
    if (neighbours[j].empty()) continue;
    std::vector<Eigen::Vector3d> rest_n;
    std::vector<double*> b{P.row(static_cast<Eigen::Index>(j)).data()};
    for (int n : neighbours[j]) rest_n.push_back(cage.V.row(n).transpose()), b.push_back(P.row(n).data());
    problem.AddResidualBlock(
        new LaplacianCost(cage.V.row(static_cast<Eigen::Index>(j)).transpose(), std::move(rest_n), o.laplacian),
        nullptr, b);
  }
  if (views.size() == 1 && o.sketch_depth > 0) {
    const Eigen::Vector3d axis = views[0].R.row(2).transpose() * (64.0 / diag);
    for (Eigen::Index j = 0; j < P.rows(); ++j)
      problem.AddResidualBlock(new AxisDisplacementCost(cage.V.row(j).transpose(), axis, o.sketch_depth), nullptr,
                               P.row(j).data());
  }
}

// Cuts a round that left the acceptable set back along its way to the furthest acceptable point
// (the start is one); returns the fraction of the way kept.
double cut_back(const std::function<bool(const Eigen::MatrixX3d&)>& valid, const Eigen::MatrixX3d& at_start,
                VertexRows& P) {
  const Eigen::MatrixX3d end = P;
  double good = 0, bad = 1;
  for (int k = 0; k < 12; ++k) {
    const double t = 0.5 * (good + bad);
    (valid(at_start + t * (end - at_start)) ? good : bad) = t;
  }
  P = at_start + good * (end - at_start);
  return good;
}

// One round's solver: dense normal Cholesky or CGNR (CageFitOptions::solver), its share of the
// iterations, a modest first trust region, silent.
ceres::Solver::Options round_solver_options(const CageFitOptions& o, const Mesh& cage, const CageFitLevel& level,
                                            int round) {
  ceres::Solver::Options so;
  // The Jacobian is dense (mean value coordinates are global: every residual depends on every
  // vertex). Dense normal equations: JᵀJ (3V × 3V) and its Cholesky factor are cheaper than a
  // QR of the tall J; conjugate gradients (CGNR) need only products with J and Jᵀ.
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  // Auto: CGNR where JᵀJ would be costly to form — a big cage, or many residual rows (several
  // views at full size); dense where the problem is small (a sketch), where exact steps
  // converged further (see cage_fit.h).
  const bool cg = o.solver == CageFitOptions::Solver::ConjugateGradients ||
                  (o.solver == CageFitOptions::Solver::Auto &&
                   (cage.V.rows() > 500 || level.residual_pixels + level.rim_points > 5000));
  if (cg) {
    so.linear_solver_type = ceres::CGNR;
    so.preconditioner_type = ceres::JACOBI;
    so.max_linear_solver_iterations = 200;
  }
  so.max_num_iterations = std::max(1, o.iterations / o.rounds + (round < o.iterations % o.rounds ? 1 : 0));
  // Ceres' default first trust region (1e4) makes the first steps wild and rejected here, each
  // rejection a full evaluation of every view; a smaller one starts closer to a damped step.
  so.initial_trust_region_radius = 1e2;
  so.function_tolerance = 1e-10, so.gradient_tolerance = 1e-12, so.parameter_tolerance = 1e-10;
  so.logging_type = ceres::SILENT;
  return so;
}

// The options and inputs checked before any work: one line naming what is wrong.
void check_fit_options(const Mesh& cage, const std::vector<Camera>& cameras, const std::vector<Image>& masks,
                       const CageFitOptions& o) {
  if (cameras.empty()) throw InvalidInput("cage fit: no cameras");
  if (masks.size() != cameras.size())
    throw InvalidInput("cage fit: " + std::to_string(masks.size()) + " masks for " + std::to_string(cameras.size()) +
                       " cameras");
  if (!o.fixed.empty() && o.fixed.size() != static_cast<std::size_t>(cage.V.rows()))
    throw InvalidInput("cage fit: " + std::to_string(o.fixed.size()) + " fixed flags for " +
                       std::to_string(cage.V.rows()) + " vertices");
  if (o.start.size() && (o.start.rows() != cage.V.rows() || !o.start.allFinite()))
    throw InvalidInput("cage fit: a start of " + std::to_string(o.start.rows()) + " vertices for a cage of " +
                       std::to_string(cage.V.rows()) + " (or not finite)");
  if (o.iterations < 1) throw InvalidInput("cage fit: at least one iteration");
  if (!(o.jacobian_cutoff >= 0 && o.jacobian_cutoff < 1))
    throw InvalidInput("cage fit: Jacobian cutoff " + std::to_string(o.jacobian_cutoff) + " outside [0, 1)");
  if (o.valid && !o.valid(o.start.size() ? o.start : cage.V))
    throw InvalidInput("cage fit: the start is not acceptable");
  if (o.levels < 1) throw InvalidInput("cage fit: at least one level");
  if (!(o.huber >= 0) || !(o.cauchy >= 0) || (o.huber > 0 && o.cauchy > 0))
    throw InvalidInput("cage fit: a Huber or a Cauchy loss (non-negative), not both");
  if (!(o.edge_weight >= 0 && std::isfinite(o.edge_weight)))
    throw InvalidInput("cage fit: edge weight " + std::to_string(o.edge_weight) + " is not a non-negative number");
  if (o.rounds < 1) throw InvalidInput("cage fit: at least one round per level");
}

// Coarser levels only where the object stays large enough to have an outline: the smallest
// extent of any view's mask (its bounding box's longer side) at least 24 pixels.
std::vector<int> level_resolutions(const std::vector<Camera>& fine, const std::vector<std::vector<float>>& fine_masks,
                                   const CageFitOptions& o) {
  double extent = std::numeric_limits<double>::infinity();
  for (std::size_t v = 0; v < fine.size(); ++v) {
    int x0 = fine[v].width, x1 = -1, y0 = fine[v].height, y1 = -1;
    for (int y = 0; y < fine[v].height; ++y)
      for (int x = 0; x < fine[v].width; ++x)
        if (fine_masks[v][static_cast<std::size_t>(y) * fine[v].width + x] >= 0.5f)
          x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    extent = std::min(extent, double(std::max(x1 - x0, y1 - y0) + 1));
  }
  std::vector<int> resolutions;
  for (int l = 0; l < o.levels; ++l) {
    const int r = o.resolution >> (o.levels - 1 - l);
    if (l == o.levels - 1 || (r >= 16 && extent * r / o.resolution >= 24)) resolutions.push_back(r);
  }
  return resolutions;
}

CageFitResult fit(const Gaussians& rest, const Mesh& cage, std::optional<CageBinding> binding,
                  const std::vector<Camera>& cameras, const std::vector<Image>& masks, const CageFitOptions& o);
}  // namespace

CageFitResult fit_cage_to_masks(const Gaussians& rest, const Mesh& cage, const std::vector<Camera>& cameras,
                                const std::vector<Image>& masks, const CageFitOptions& o) {
  return fit(rest, cage, std::nullopt, cameras, masks, o);
}

CageFitResult fit_cage_to_masks(const Gaussians& rest, const Mesh& cage, CageBinding binding,
                                const std::vector<Camera>& cameras, const std::vector<Image>& masks,
                                const CageFitOptions& o) {
  return fit(rest, cage, std::move(binding), cameras, masks, o);
}

namespace {
CageFitResult fit(const Gaussians& rest, const Mesh& cage, std::optional<CageBinding> binding,
                  const std::vector<Camera>& cameras, const std::vector<Image>& masks, const CageFitOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  check_fit_options(cage, cameras, masks, o);
  // The finest level first: its masks are checked before any work, and give IoU before and after.
  std::vector<Camera> fine;
  for (const Camera& c : cameras) fine.push_back(scaled_camera(c, o.resolution));
  const std::vector<std::vector<float>> fine_masks = level_masks(fine, cameras, masks);
  const std::vector<int> resolutions = level_resolutions(fine, fine_masks, o);

  SilhouetteScene scene = binding ? SilhouetteScene(rest, cage, std::move(*binding), fine, o.raster)
                                  : SilhouetteScene(rest, cage, fine, o.raster);
  scene.set_jacobian_cutoff(o.jacobian_cutoff);
  const Eigen::MatrixX3d start = o.start.size() ? o.start : cage.V;
  // The actual silhouettes at V for `views` (the stand-in's own without CageFitOptions::actual,
  // or where it gives none).
  auto actual_alpha = [&](const Eigen::MatrixX3d& V, const std::vector<Camera>& views) {
    std::vector<std::vector<float>> a;
    if (o.actual) a = o.actual(V, views);
    for (std::size_t v = 0; v < views.size(); ++v)
      if (a.size() != views.size() || a[v].size() != static_cast<std::size_t>(views[v].width) * views[v].height) {
        a.clear();
        for (std::size_t w = 0; w < views.size(); ++w) a.push_back(scene.alpha_image(V, static_cast<int>(w)));
        break;
      }
    return a;
  };
  CageFitResult r;
  {
    const std::vector<std::vector<float>> a = actual_alpha(start, fine);
    for (std::size_t v = 0; v < fine.size(); ++v) {
      r.iou_before.push_back(silhouette_iou(a[v], fine_masks[v]));
      if (o.actual)
        r.stand_in_iou_before.push_back(silhouette_iou(scene.alpha_image(start, static_cast<int>(v)), fine_masks[v]));
    }
  }

  VertexRows P = start;
  const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  std::vector<Eigen::Vector4d> q(static_cast<std::size_t>(P.rows()), Eigen::Vector4d(1, 0, 0, 0));
  const std::vector<ArapEdge> edges = o.arap > 0 ? arap_edges(cage, o.weights) : std::vector<ArapEdge>{};
  std::vector<std::vector<int>> neighbours(static_cast<std::size_t>(cage.V.rows()));
  if (o.laplacian > 0)
    for (const ArapEdge& e : arap_edges(cage, EdgeWeights::Uniform))
      neighbours[static_cast<std::size_t>(e.i)].push_back(e.j);
  // The inversion samples, picked again each round: 1000 of the Gaussians the cage moves, evenly
  // strided, and the 1000 with the smallest det J as the round starts (where a fold would begin:
  // near the cage, where the coordinates' gradients are large).
  std::vector<std::uint32_t> moving;
  if (o.inversion > 0)
    for (Eigen::Index i = 0; i < rest.size(); ++i)
      if (scene.binding().inside(i) >= 0.5f) moving.push_back(static_cast<std::uint32_t>(i));
  auto inversion_samples = [&](const Eigen::MatrixX3d& V) {
    std::vector<std::uint32_t> out;
    if (moving.empty()) return out;
    const std::size_t stride = std::max<std::size_t>(1, (moving.size() + 999) / 1000);
    for (std::size_t k = 0; k < moving.size(); k += stride) out.push_back(moving[k]);
    const std::vector<double> det = scene.determinants(V);
    std::vector<std::uint32_t> low = moving;
    const std::size_t keep = std::min<std::size_t>(1000, low.size());
    std::partial_sort(low.begin(), low.begin() + static_cast<std::ptrdiff_t>(keep), low.end(),
                      [&](std::uint32_t a, std::uint32_t b) { return det[a] < det[b] || (det[a] == det[b] && a < b); });
    out.insert(out.end(), low.begin(), low.begin() + static_cast<std::ptrdiff_t>(keep));
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };
  for (std::size_t l = 0; l < resolutions.size(); ++l) {
    const int res = resolutions[l];
    std::vector<Camera> views;
    for (const Camera& c : cameras) views.push_back(scaled_camera(c, res));
    const std::vector<std::vector<float>> target =
        l + 1 == resolutions.size() ? fine_masks : level_masks(views, cameras, masks);
    scene.set_views(views);
    const int pad = std::max(4, res / 4);
    std::vector<DistanceField> mask_fields;
    for (std::size_t v = 0; v < views.size(); ++v)
      mask_fields.push_back(signed_distance(target[v], views[v].width, views[v].height, pad));
    const double unit = 64.0 / res;  // one pixel here in 64-pixel units
    // Rounds: the pixels and rim points are picked from the render at the round's start, so a
    // level is split in rounds that pick again as the outlines move.
    for (int round = 0; round < o.rounds; ++round) {
      const auto tl = std::chrono::steady_clock::now();
      CageFitLevel level;
      level.resolution = res;
      const Eigen::MatrixX3d at_start = P;
      const Gaussians now = o.boundary > 0 ? scene.deformed(at_start) : Gaussians{};
      ceres::Problem problem;
      std::vector<double*> blocks;
      for (Eigen::Index j = 0; j < P.rows(); ++j) blocks.push_back(P.row(j).data());
      const std::vector<std::vector<float>> seen =
          o.actual ? actual_alpha(at_start, views) : std::vector<std::vector<float>>{};
      for (std::size_t v = 0; v < views.size(); ++v) {
        const std::vector<float> alpha = scene.alpha_image(at_start, static_cast<int>(v));
        const DistanceField render_field = signed_distance(alpha, views[v].width, views[v].height, pad);
        // With an actual silhouette: the pixels where it disagrees with the mask, and the mask
        // values shifted by its difference from the stand-in's (see CageFitOptions::actual).
        const DistanceField seen_field =
            o.actual ? signed_distance(seen[v], views[v].width, views[v].height, pad) : render_field;
        std::vector<std::uint32_t> pixels = band_pixels(seen_field, mask_fields[v], std::max(3.0, res / 32.0));
        std::vector<float> values;
        for (std::uint32_t p : pixels)
          values.push_back(o.actual ? static_cast<float>(target[v][p] - (sharpened_alpha(seen[v][p], o.sharpness) -
                                                                         sharpened_alpha(alpha[p], o.sharpness)))
                                    : target[v][p]);
        std::vector<float> weights;
        if (o.edge_weight > 0)
          for (std::uint32_t p : pixels) {
            const double d = mask_fields[v].at(static_cast<int>(p % static_cast<std::uint32_t>(views[v].width)),
                                               static_cast<int>(p / static_cast<std::uint32_t>(views[v].width)));
            weights.push_back(static_cast<float>(1 + o.edge_weight * std::exp(-0.5 * d * d)));
          }
        level.residual_pixels += pixels.size();
        problem.AddResidualBlock(new SilhouetteCost(scene, static_cast<int>(v), std::move(pixels), std::move(values),
                                                    unit * unit, o.huber, o.sharpness, o.cauchy, std::move(weights)),
                                 nullptr, blocks);
        if (o.boundary <= 0) continue;
        // Rim points of the render as it is now; the residual in 64-pixel units (weight unit²),
        // their count growing with the resolution (weight unit), so the term means the same at
        // every level.
        const std::vector<RimPoint> rim = rim_points(now, scene.binding(), views[v], render_field);
        if (rim.empty()) continue;
        level.rim_points += rim.size();
        problem.AddResidualBlock(new BoundaryCost(scene, static_cast<int>(v), rim, mask_fields[v],
                                                  o.boundary * unit * unit * unit, o.boundary_huber / unit),
                                 nullptr, blocks);
      }
      add_regularisers(problem, P, q, cage, edges, neighbours, views, diag, o);
      if (!moving.empty())
        problem.AddResidualBlock(new InversionCost(scene, inversion_samples(at_start), o.inversion), nullptr, blocks);
      for (auto& qi : q)
        if (problem.HasParameterBlock(qi.data())) problem.SetManifold(qi.data(), new ceres::QuaternionManifold);
      for (std::size_t j = 0; j < o.fixed.size(); ++j)
        if (o.fixed[j]) problem.SetParameterBlockConstant(P.row(static_cast<Eigen::Index>(j)).data());
      ceres::Solver::Options so = round_solver_options(o, cage, level, round);
      CageFitProgress at;
      at.level = static_cast<int>(l), at.levels = static_cast<int>(resolutions.size()), at.resolution = res;
      at.round = round, at.rounds = o.rounds;
      Progress cb(o, at, level.cost);
      so.callbacks.push_back(&cb);
      ceres::Solver::Summary summary;
      ceres::Solve(so, &problem, &summary);
      if (o.valid && !o.valid(P)) level.kept = cut_back(o.valid, at_start, P);
      level.iterations = static_cast<int>(summary.iterations.size()) - 1;
      level.termination =
          std::string(ceres::TerminationTypeToString(summary.termination_type)) + ": " + summary.message;
      level.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tl).count();
      r.iterations += level.iterations;
      r.termination = level.termination;
      r.levels.push_back(std::move(level));
      if (summary.termination_type == ceres::CONVERGENCE && round > 0) break;
    }
  }
  r.fitted = cage;
  r.fitted.V = P;
  scene.set_views(fine);
  {
    const std::vector<std::vector<float>> a = actual_alpha(r.fitted.V, fine);
    for (std::size_t v = 0; v < fine.size(); ++v) {
      r.iou_after.push_back(silhouette_iou(a[v], fine_masks[v]));
      if (o.actual)
        r.stand_in_iou_after.push_back(
            silhouette_iou(scene.alpha_image(r.fitted.V, static_cast<int>(v)), fine_masks[v]));
    }
  }
  r.arap_energy = arap_energy(cage, r.fitted, arap_edges(cage, EdgeWeights::Uniform));
  std::tie(r.det_min, r.det_max) = scene.det_range(r.fitted.V);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace

}  // namespace sd
