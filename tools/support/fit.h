#pragma once
// What the cage-fit tools (cagefit, fitbench) share: the solver flag, the per-round report, an
// edit's maps with its last inner cage moved, and a field's renders through them.
// Header-only: only tools that link sd::optim and sd::radiance include it.
#include <sd/core/error.h>
#include <sd/optim/cage_fit.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/edit/apply.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace sd::tools {

/// --solver auto|dense|cg (the CLI option checks the value).
inline CageFitOptions::Solver parse_fit_solver(const std::string& s) {
  return s == "dense" ? CageFitOptions::Solver::Dense
         : s == "cg"  ? CageFitOptions::Solver::ConjugateGradients
                      : CageFitOptions::Solver::Auto;
}

/// One entry per round of each level: resolution, residual pixels, rim points, iterations, cost
/// per iteration, Ceres' termination, seconds.
inline nlohmann::json fit_levels_json(const CageFitResult& r) {
  nlohmann::json levels = nlohmann::json::array();
  for (const CageFitLevel& l : r.levels)
    levels.push_back({{"resolution", l.resolution},
                      {"residual_pixels", l.residual_pixels},
                      {"rim_points", l.rim_points},
                      {"iterations", l.iterations},
                      {"cost_per_iteration", l.cost},
                      {"termination", l.termination},
                      {"step_kept", l.kept},
                      {"seconds", l.seconds}});
  return levels;
}

/// The maps of `spec`'s edits with the last edit's inner cage at `target`: InvalidInput when that
/// is no edit (the fitted cage leaves or crosses its outer cage, or intersects itself).
inline std::vector<NestedCageMap> maps_with_last(const EditFile& spec, const Eigen::MatrixX3d& target) {
  std::vector<NestedCageMap> maps = edit_maps(spec);
  const EditEntry& last = spec.edits.back();
  try {
    maps.back() = NestedCageMap(last.inner, target, last.outer, last.options);
  } catch (const InvalidInput& e) {
    throw InvalidInput(std::string("the fitted inner cage is not a valid edit (") + e.what() +
                       "): grow the outer cage, hold vertices with --fixed or raise --arap");
  }
  return maps;
}

/// CageFitOptions::valid for the last edit of `spec`: its inner cage at V makes a valid edit.
inline auto valid_last_edit(const EditFile& spec) {
  return [&spec](const Eigen::MatrixX3d& V) {
    try {
      const EditEntry& last = spec.edits.back();
      const NestedCageMap check(last.inner, V, last.outer, last.options);
      return true;
    } catch (const InvalidInput&) {
      return false;
    }
  };
}

/// A radiance field seen through edits as nerfedit renders it: the warp (on its grid) and the
/// edited occupancy.
struct FieldView {
  FieldWarp warp;
  OccupancyGrid occupancy;
  FieldView(const NerfModel& model, std::vector<NestedCageMap> maps) : warp(std::move(maps)) {
    occupancy = edited_occupancy(model, warp);
    warp.use_grid(InverseGridOptions{}, &model, &occupancy);
  }
  std::vector<float> alpha(const NerfModel& model, const Camera& cam) const {
    return model.render(cam, {0, 0, 0}, 0, &warp, &occupancy).alpha;
  }
};

/// Density Gaussians per occupied cell along each axis for a fit at `resolution` pixels: the
/// cell's size in pixels at the centre of the field's occupied content, seen by the nearest of
/// `cameras` (scaled to that resolution), rounded, 1 to 4 — so that each Gaussian is about a
/// pixel across: coarser ones quantise the outline, finer ones only cost time.
inline int auto_subdivisions(const NerfModel& model, const std::vector<Camera>& cameras, int resolution) {
  const auto points = occupied_points(model);
  const Eigen::Vector3d centre = points.colwise().mean().cast<double>().transpose();
  Eigen::Vector3d lo, ext;
  model.unit_frame(lo, ext);
  const double cell = ext.maxCoeff() / model.occupancy().resolution();
  double pixels = 0;
  for (const Camera& c : cameras) {
    const Camera s = scaled_camera(c, resolution);
    const double depth = (c.R * centre + c.t).z();
    if (depth > 0) pixels = std::max(pixels, cell * std::max(s.fx, s.fy) / depth);
  }
  return std::clamp(static_cast<int>(std::lround(pixels)), 1, 4);
}

/// CageFitOptions::actual for a field fitted through the last edit of `spec`: its renders through
/// the edits with that edit's inner cage at V (nothing where V is no edit).
inline auto field_silhouettes(const NerfModel& model, const EditFile& spec) {
  return [&model, &spec](const Eigen::MatrixX3d& V, const std::vector<Camera>& views) {
    std::vector<std::vector<float>> out;
    try {
      const FieldView f(model, maps_with_last(spec, V));
      for (const Camera& c : views) out.push_back(f.alpha(model, c));
    } catch (const InvalidInput&) {
      out.clear();
    }
    return out;
  };
}

}  // namespace sd::tools
