#pragma once
// What the cage-fit tools (cagefit, fitbench) share: the solver flag and the per-round report.
// Header-only: only tools that link sd::optim include it.
#include <sd/optim/cage_fit.h>

#include <nlohmann/json.hpp>
#include <string>

namespace sd::tools {

/// --solver auto|dense|cg (the CLI option checks the value).
inline optim::CageFitOptions::Solver parse_fit_solver(const std::string& s) {
  return s == "dense" ? optim::CageFitOptions::Solver::Dense
         : s == "cg"  ? optim::CageFitOptions::Solver::ConjugateGradients
                      : optim::CageFitOptions::Solver::Auto;
}

/// One entry per round of each level: resolution, residual pixels, rim points, iterations, cost
/// per iteration, Ceres' termination, seconds.
inline nlohmann::json fit_levels_json(const optim::CageFitResult& r) {
  nlohmann::json levels = nlohmann::json::array();
  for (const optim::CageFitLevel& l : r.levels)
    levels.push_back({{"resolution", l.resolution},
                      {"residual_pixels", l.residual_pixels},
                      {"rim_points", l.rim_points},
                      {"iterations", l.iterations},
                      {"cost_per_iteration", l.cost},
                      {"termination", l.termination},
                      {"seconds", l.seconds}});
  return levels;
}

}  // namespace sd::tools
