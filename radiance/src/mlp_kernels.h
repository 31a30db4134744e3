#pragma once
// Dense kernels of the MLPs, written once with GCC/Clang vector extensions and compiled per
// instruction set (mlp_kernels_*.cpp include this inside their own namespace, so no function is
// shared between translation units built with different flags).
//
//   rows_times(in, n, p, M, q, out):  out (n×q) = in (n×p) · M (p×q), all row-major
//   add_outer(d, n, m, a, k, G):      G (m×k) += dᵀ (m×n) · a (n×k)
//
// Each output row is accumulated in registers, eight columns a vector, over the p inputs in
// order: the same sums in the same order whatever the batch or thread count.
#include <algorithm>
#include <cstddef>
#include <cstring>

namespace kernels_detail {

typedef float v8 __attribute__((vector_size(32)));

inline v8 load(const float* p) {
  v8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store(float* p, v8 v) { std::memcpy(p, &v, sizeof v); }
inline v8 splat(float x) { return v8{x, x, x, x, x, x, x, x}; }

// out row i, columns [c0, c0 + 8C), over all p inputs.
template <int C>
inline void row_block(const float* in, std::size_t p, const float* M, std::size_t q, std::size_t c0, float* out) {
  v8 acc[C];
  for (int c = 0; c < C; ++c) acc[c] = splat(0.0f);
  for (std::size_t j = 0; j < p; ++j) {
    const v8 x = splat(in[j]);
    const float* m = M + j * q + c0;
    for (int c = 0; c < C; ++c) acc[c] += x * load(m + 8 * c);
  }
  for (int c = 0; c < C; ++c) store(out + c0 + 8 * c, acc[c]);
}

// Two rows at once, columns [c0, c0 + 32): each load of M feeds two rows' sums.
inline void two_rows_32(const float* in0, const float* in1, std::size_t p, const float* M, std::size_t q, std::size_t c0, float* out0,
                        float* out1) {
  v8 a0[4], a1[4];
  for (int c = 0; c < 4; ++c) a0[c] = a1[c] = splat(0.0f);
  for (std::size_t j = 0; j < p; ++j) {
    const v8 x0 = splat(in0[j]), x1 = splat(in1[j]);
    const float* m = M + j * q + c0;
    for (int c = 0; c < 4; ++c) {
      v8 w = load(m + 8 * c);
#ifdef __AVX__
      asm("" : "+x"(w));  // one load for both rows (else the compiler folds it into each multiply-add)
#endif
      a0[c] += x0 * w;
      a1[c] += x1 * w;
    }
  }
  for (int c = 0; c < 4; ++c) store(out0 + c0 + 8 * c, a0[c]), store(out1 + c0 + 8 * c, a1[c]);
}

inline void rows_times(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t q, float* out) {
  std::size_t i = 0;
  if (q % 32 == 0)  // the field's hidden layers: 64 wide
    for (; i + 2 <= n; i += 2)
      for (std::size_t c0 = 0; c0 < q; c0 += 32) two_rows_32(in + i * p, in + (i + 1) * p, p, M, q, c0, out + i * q, out + (i + 1) * q);
  for (; i < n; ++i) {
    const float* x = in + i * p;
    float* o = out + i * q;
    std::size_t c0 = 0;
    for (; c0 + 64 <= q; c0 += 64) row_block<8>(x, p, M, q, c0, o);
    switch ((q - c0) / 8) {
      case 7: row_block<7>(x, p, M, q, c0, o); break;
      case 6: row_block<6>(x, p, M, q, c0, o); break;
      case 5: row_block<5>(x, p, M, q, c0, o); break;
      case 4: row_block<4>(x, p, M, q, c0, o); break;
      case 3: row_block<3>(x, p, M, q, c0, o); break;
      case 2: row_block<2>(x, p, M, q, c0, o); break;
      case 1: row_block<1>(x, p, M, q, c0, o); break;
      default: break;
    }
    c0 += (q - c0) / 8 * 8;
    for (; c0 < q; ++c0) {  // the last q % 8 columns
      float s = 0;
      for (std::size_t j = 0; j < p; ++j) s += x[j] * M[j * q + c0];
      o[c0] = s;
    }
  }
}

// G rows r and r+1 (when two), columns [c0, c0 + 8C), over rows [0, n) of d and a.
template <int C, int R>
inline void outer_block(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, std::size_t r, std::size_t c0, float* G) {
  v8 acc[R][C];
  for (int s = 0; s < R; ++s)
    for (int c = 0; c < C; ++c) acc[s][c] = load(G + (r + s) * k + c0 + 8 * c);
  for (std::size_t i = 0; i < n; ++i) {
    v8 x[C];
    for (int c = 0; c < C; ++c) x[c] = load(a + i * k + c0 + 8 * c);
    for (int s = 0; s < R; ++s) {
      const v8 w = splat(d[i * m + r + s]);
      for (int c = 0; c < C; ++c) acc[s][c] += w * x[c];
    }
  }
  for (int s = 0; s < R; ++s)
    for (int c = 0; c < C; ++c) store(G + (r + s) * k + c0 + 8 * c, acc[s][c]);
}

template <int C>
inline void outer_columns(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, std::size_t c0, float* G) {
  std::size_t r = 0;
  for (; r + 2 <= m; r += 2) outer_block<C, 2>(d, n, m, a, k, r, c0, G);
  for (; r < m; ++r) outer_block<C, 1>(d, n, m, a, k, r, c0, G);
}

inline void add_outer(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G) {
  std::size_t c0 = 0;
  for (; c0 + 32 <= k; c0 += 32) outer_columns<4>(d, n, m, a, k, c0, G);
  for (; c0 + 8 <= k; c0 += 8) outer_columns<1>(d, n, m, a, k, c0, G);
  for (; c0 < k; ++c0)  // the last k % 8 columns
    for (std::size_t r = 0; r < m; ++r) {
      float s = G[r * k + c0];
      for (std::size_t i = 0; i < n; ++i) s += d[i * m + r] * a[i * k + c0];
      G[r * k + c0] = s;
    }
}

}  // namespace kernels_detail
