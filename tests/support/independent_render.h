#pragma once
// An independent renderer for tests: [3dgs-raster] written again from the formulas, in double
// precision with std::exp and Eigen, sharing no code with sd::splat's rasterizers.
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <vector>

namespace sd::test {

/// Real SH basis function k (0..15) with the Condon–Shortley phase, from the textbook
/// normalizations (independent of the rasterizer's constant table).
double sh_basis(int k, double x, double y, double z);

/// RGB (W·H·3, row-major) of `g` seen by `cam` over `background`.
std::vector<double> independent_render(const Gaussians& g, const Camera& cam, const double background[3]);

}  // namespace sd::test
