// The grid binding's interpolation, eight points at a time: the cubic B-spline weights of each
// point's position in its cell and the tensor product of its cell's 4³ coefficients contracted one
// axis at a time (z, y, x), value and derivatives — GridBinding::interpolate's formulas and order,
// lane by lane in vector registers. Included by grid_kernel_sse2.cpp, grid_kernel_avx2.cpp and
// grid_kernel_avx512.cpp (compiled for their instruction sets, -ffp-contract=off: every variant
// and the scalar path round the same way), each defining SD_GRID_KERNEL_NAME.
#include "grid_kernel.h"

namespace sd::detail {
namespace {
constexpr int W = kGridLanes;
typedef double vd __attribute__((vector_size(8 * W)));
}  // namespace

void SD_GRID_KERNEL_NAME(GridLanes& g) {
  const int n = g.n;
  // Weights per axis (cubic_bspline_weights): w[a][i], dw[a][i] for nodes i − 1 … i + 2.
  vd w[3][4], dw[3][4];
  for (int a = 0; a < 3; ++a) {
    vd t;
    for (int l = 0; l < W; ++l) t[l] = g.t[a][l < n ? l : 0];
    const vd s = 1 - t, t2 = t * t, t3 = t2 * t;
    w[a][0] = s * s * s / 6, w[a][1] = (3 * t3 - 6 * t2 + 4) / 6, w[a][2] = (-3 * t3 + 3 * t2 + 3 * t + 1) / 6;
    w[a][3] = t3 / 6;
    dw[a][0] = -s * s / 2, dw[a][1] = (9 * t2 - 12 * t) / 6, dw[a][2] = (-9 * t2 + 6 * t + 3) / 6, dw[a][3] = t2 / 2;
  }
  const float* block[W];
  for (int l = 0; l < W; ++l) block[l] = g.block[l < n ? l : 0];
  vd S[48] = {}, Sz[48] = {};  // [y][x][component]
  for (int z = 0; z < 4; ++z)
    for (int k = 0; k < 48; ++k) {
      vd v;
      for (int l = 0; l < W; ++l) v[l] = static_cast<double>(block[l][48 * z + k]);
      S[k] += w[2][z] * v, Sz[k] += dw[2][z] * v;
    }
  vd T[12] = {}, Ty[12] = {}, Tz[12] = {};  // [x][component]
  for (int q = 0; q < 4; ++q)
    for (int k = 0; k < 12; ++k) {
      T[k] += w[1][q] * S[12 * q + k], Ty[k] += dw[1][q] * S[12 * q + k], Tz[k] += w[1][q] * Sz[12 * q + k];
    }
  vd v[3] = {}, gr[3][3] = {};
  for (int a = 0; a < 4; ++a)
    for (int e = 0; e < 3; ++e) {
      v[e] += w[0][a] * T[3 * a + e];
      gr[e][0] += dw[0][a] * T[3 * a + e], gr[e][1] += w[0][a] * Ty[3 * a + e], gr[e][2] += w[0][a] * Tz[3 * a + e];
    }
  for (int l = 0; l < n; ++l) {
    for (int e = 0; e < 3; ++e) g.d[e][l] = v[e][l];
    for (int e = 0; e < 3; ++e)
      for (int a = 0; a < 3; ++a) g.J[3 * e + a][l] = gr[e][a][l] / g.h;
  }
}

}  // namespace sd::detail
