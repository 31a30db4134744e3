// 3DGS scenes: PLY (binary either endianness, ASCII, PlayCanvas compressed), .splat, SPZ, SOG.
#include <sd/splat/scene_io.h>

#include <limits>

#include "target.h"

namespace {

void check_scene(const sd::LoadedScene& s, bool dropped_invalid) {
  using sd::fuzz::check;
  const sd::Gaussians& g = s.gaussians;
  const auto n = g.size();
  check(g.sh_degree >= 0 && g.sh_degree <= 3, "scene: SH degree out of 0..3");
  check(g.rotations.rows() == n && g.log_scales.rows() == n && g.opacity_logits.size() == n && g.sh.rows() == n,
        "scene: arrays of different lengths");
  check(g.sh.cols() == 3 * g.sh_coeffs(), "scene: SH columns do not match the degree");
  for (const auto& e : g.extras)
    check(static_cast<Eigen::Index>(e.values.size()) == n, "scene: an extra property of another length");
  // (An infinite opacity logit is accepted: opacity exactly 0 or 1, as real scenes store it; so is a
  // log-scale of −inf, a scale of exactly 0.)
  check(g.means.allFinite() && g.rotations.allFinite() && !g.log_scales.array().isNaN().any() &&
            !(g.log_scales.array() == std::numeric_limits<float>::infinity()).any() &&
            !g.opacity_logits.array().isNaN().any() && g.sh.allFinite(),
        "scene: accepted non-finite values");
  for (Eigen::Index i = 0; i < n; ++i) check(g.rotations.row(i).squaredNorm() > 0, "scene: accepted a zero quaternion");
  check(dropped_invalid || s.stats.dropped_nonfinite + s.stats.dropped_zero_quaternion == 0,
        "scene: dropped without being asked");
  check(static_cast<std::size_t>(n) + s.stats.dropped_nonfinite + s.stats.dropped_zero_quaternion == s.stats.read,
        "scene: records read do not add up");
}

bool run(const std::uint8_t* data, std::size_t size, const char* extension) {
  // The first byte chooses whether invalid records are dropped or refused; the rest is the file.
  if (size == 0) return false;
  sd::ReadOptions o;
  o.drop_invalid = data[0] & 1;
  const auto path = sd::fuzz::scratch_file(data + 1, size - 1, extension);
  return sd::fuzz::refusal_ok([&] { check_scene(sd::load_gaussians(path, o), o.drop_invalid); });
}

}  // namespace

SD_FUZZ_TARGET(scene_ply) { return run(data, size, ".ply"); }
SD_FUZZ_TARGET(scene_splat) { return run(data, size, ".splat"); }
SD_FUZZ_TARGET(scene_spz) { return run(data, size, ".spz"); }
SD_FUZZ_TARGET(scene_sog) { return run(data, size, ".sog"); }
