#pragma once
// What the tool tests share: running a tool, and the scenes several tools' tests start from.
#include <sd/core/rng.h>
#include <sd/splat/gaussians.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "fixtures.h"

namespace sd::test {

using Run = ToolRun;
/// Runs a tool of this build ("splatdeform a.ply …") in `dir`.
inline Run run(const std::string& args, const std::filesystem::path& dir) { return run_tool(args, dir); }

// A bar of Gaussians along x (a limb to bend), SH degree 1, with extra properties to keep.
inline Gaussians limb_scene() {
  Rng rng(21);
  Gaussians g;
  g.resize(2000, 1);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    const double x = rng.uniform(-1, 1), a = rng.uniform(0, 2 * M_PI), r = 0.18 * std::sqrt(rng.uniform());
    g.means.row(i) << static_cast<float>(x), static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a));
    g.log_scales.row(i) << std::log(0.03f), std::log(0.02f), std::log(0.01f);
    g.rotations.row(i) << static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
        static_cast<float>(rng.normal()), static_cast<float>(rng.normal());
    g.opacity_logits(i) = 2.0f;
    for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.3 * rng.normal());
  }
  ExtraProperty label{"label", PlyType::UInt8, {}};
  ExtraProperty weight{"training_weight", PlyType::Float32, {}};
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    label.values.push_back(static_cast<double>(i % 7));
    weight.values.push_back(static_cast<double>(static_cast<float>(0.25 * (i % 5))));
  }
  g.extras = {label, weight};
  return g;
}

}  // namespace sd::test
