#pragma once
// The grid binding's batched interpolation kernel: plain data only (no Eigen or standard library
// headers), because it is compiled once per instruction set (grid_kernel_sse2/avx2/avx512.cpp) and
// an inline function shared with baseline units could otherwise be taken from the wrong one.
// Private to sd::core (grid_binding.cpp fills the lanes and picks the kernel).
namespace sd::detail {

inline constexpr int kGridLanes = 8;

// Up to kGridLanes points, each in an interpolated cell: the cell's packed coefficients (192
// floats, [z][y][x][component], GridBinding::pack) and the point's position in it, t ∈ [0, 1]³.
struct GridLanes {
  int n = 0;
  const float* block[kGridLanes];
  double t[3][kGridLanes];
  double h = 1;             // the cell size
  double d[3][kGridLanes];  // out: the displacement
  double J[9][kGridLanes];  // out: its Jacobian ∂d/∂x, row-major (no identity added)
};

using GridKernel = void (*)(GridLanes& lanes);
void grid_lanes_sse2(GridLanes& lanes);
void grid_lanes_avx2(GridLanes& lanes);
void grid_lanes_avx512(GridLanes& lanes);

}  // namespace sd::detail
