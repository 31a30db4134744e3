#pragma once
// The grid binding's interpolation kernel: plain data only (no Eigen or standard library headers),
// because it is compiled once per instruction set (grid_kernel_sse2/avx2/avx512.cpp) and an inline
// function shared with baseline units could otherwise be taken from the wrong one. Private to
// sd::core (grid_binding.cpp fills the batch and picks the kernel).
namespace sd::detail {

inline constexpr int kGridBatch = 32;

// Up to kGridBatch points, each in an interpolated cell: the cell's 16 rows (z, y) of 4 nodes
// along x, 4 floats each (3 components and a zero), at coefficients + rows[k][4 z + y]
// (GridBinding::pack), and the point's position in it, t ∈ [0, 1]³.
struct GridPoints {
  int n = 0;
  const float* coefficients = nullptr;
  const int* rows[kGridBatch];
  float t[kGridBatch][3];
  double h = 1;             // the cell size
  double d[kGridBatch][3];  // out: the displacement
  double J[kGridBatch][9];  // out: its Jacobian ∂d/∂x, row-major (no identity added)
};

using GridKernel = void (*)(GridPoints& points);
void grid_points_sse2(GridPoints& points);
void grid_points_avx2(GridPoints& points);
void grid_points_avx512(GridPoints& points);

}  // namespace sd::detail
