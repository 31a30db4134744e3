// The grid binding's interpolation, point by point with the components in vector registers: the
// cubic B-spline weights of the point's position in its cell, then the tensor product of the
// cell's 4³ coefficients — 16 rows (z, y) of 16 floats (4 nodes along x × 3 components and a
// zero), shared with the neighbouring cells — contracted one axis at a time: z over the four y
// rows, y over those rows, x across each row's four groups, for the value and its three
// derivatives, in float. Included by grid_kernel_sse2.cpp, grid_kernel_avx2.cpp and
// grid_kernel_avx512.cpp (compiled for their instruction sets, -ffp-contract=off: every variant
// rounds the same way and gives the same bits), each defining SD_GRID_KERNEL_NAME.
// GridBinding::map and the binding's own error probes use it too, so what the probes measured is
// what a deformation gets.
#include "grid_kernel.h"

namespace sd::detail {
namespace {
typedef float vf __attribute__((vector_size(64)));  // a y row: 4 x × 4 components
typedef float v4 __attribute__((vector_size(16)));

inline vf load_row(const float* p) {
  vf r;
  __builtin_memcpy(&r, p, sizeof r);
  return r;
}
// Σ over the row's four x groups: (g0 + g2) + (g1 + g3), a component each.
inline v4 sum_groups(vf v) {
  typedef float v8 __attribute__((vector_size(32)));
  const v8 half = __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7) +
                  __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15);
  return __builtin_shufflevector(half, half, 0, 1, 2, 3) + __builtin_shufflevector(half, half, 4, 5, 6, 7);
}
}  // namespace

void SD_GRID_KERNEL_NAME(GridPoints& g) {
  for (int k = 0; k < g.n; ++k) {
    // Weights per axis, the three axes in one vector (cubic_bspline_weights' polynomials, in
    // float): w[i][a], dw[i][a] for nodes i − 1 … i + 2.
    const v4 t = {g.t[k][0], g.t[k][1], g.t[k][2], 0}, s = 1 - t, t2 = t * t, t3 = t2 * t;
    constexpr float sixth = 1.0f / 6, two_thirds = 2.0f / 3;
    const v4 w[4] = {s * s * s * sixth, 0.5f * t3 - t2 + two_thirds, -0.5f * t3 + 0.5f * t2 + 0.5f * t + sixth,
                     t3 * sixth};
    const v4 dw[4] = {-0.5f * (s * s), 1.5f * t2 - 2 * t, -1.5f * t2 + t + 0.5f, 0.5f * t2};
    const int* rows = g.rows[k];
    vf S[4] = {}, Sz[4] = {};  // per y row: Σ_z w, Σ_z w'
    for (int z = 0; z < 4; ++z)
      for (int y = 0; y < 4; ++y) {
        const vf row = load_row(g.coefficients + rows[4 * z + y]);
        S[y] += w[z][2] * row, Sz[y] += dw[z][2] * row;
      }
    vf T = {}, Ty = {}, Tz = {};  // per x group: Σ_y w S, Σ_y w' S, Σ_y w Sz
    for (int y = 0; y < 4; ++y) T += w[y][1] * S[y], Ty += dw[y][1] * S[y], Tz += w[y][1] * Sz[y];
    const vf wx = {w[0][0], w[0][0], w[0][0], w[0][0], w[1][0], w[1][0], w[1][0], w[1][0],
                   w[2][0], w[2][0], w[2][0], w[2][0], w[3][0], w[3][0], w[3][0], w[3][0]};
    const vf dwx = {dw[0][0], dw[0][0], dw[0][0], dw[0][0], dw[1][0], dw[1][0], dw[1][0], dw[1][0],
                    dw[2][0], dw[2][0], dw[2][0], dw[2][0], dw[3][0], dw[3][0], dw[3][0], dw[3][0]};
    const v4 v = sum_groups(wx * T), gx = sum_groups(dwx * T), gy = sum_groups(wx * Ty), gz = sum_groups(wx * Tz);
    for (int e = 0; e < 3; ++e) {
      g.d[k][e] = static_cast<double>(v[e]);
      g.J[k][3 * e + 0] = static_cast<double>(gx[e]) / g.h;
      g.J[k][3 * e + 1] = static_cast<double>(gy[e]) / g.h;
      g.J[k][3 * e + 2] = static_cast<double>(gz[e]) / g.h;
    }
  }
}

}  // namespace sd::detail
