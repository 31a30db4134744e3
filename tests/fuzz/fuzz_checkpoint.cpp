// Radiance-field checkpoints (.ngp), loaded and rendered at 4×4 pixels.
#include <sd/radiance/nerf.h>

#include <cmath>

#include "target.h"

SD_FUZZ_TARGET(checkpoint) {
  const auto path = sd::fuzz::scratch_file(data, size, ".ngp");
  return sd::fuzz::refusal_ok([&] {
    const sd::NerfModel m = sd::NerfModel::load(path);
    sd::Camera c;
    c.width = c.height = 4;
    c.fx = c.fy = 4, c.cx = c.cy = 1.5;
    const auto lo = m.box_lo(), hi = m.box_hi();
    const Eigen::Vector3d mid((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    const double back = 2.0 * (Eigen::Vector3d(hi[0], hi[1], hi[2]) - mid).norm() + 1.0;
    c.set_pose(mid - Eigen::Vector3d(0, 0, back), Eigen::Matrix3d::Identity());
    const sd::NerfModel::Render r = m.render(c, {1, 1, 1}, 1);
    sd::fuzz::check(r.rgb.width == 4 && r.rgb.height == 4 && r.alpha.size() == 16,
                    "checkpoint: render of the wrong size");
  });
}
