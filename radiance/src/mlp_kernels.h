#pragma once
// Dense kernels of the MLPs, written once with GCC/Clang vector extensions and compiled per
// instruction set (mlp_kernels_*.cpp include this inside their own namespace, so no function is
// shared between translation units built with different flags). SD_MLP_VECTOR_FLOATS (8 or 16)
// is the widest vector a unit uses.
//
//   rows_times(in, n, p, M, ldm, q, out):  out (n×q) = in (n×p) · M (p×q, rows ldm apart)
//   rows_dot(in, n, p, Wt, q, out):        out (n×q) = in (n×p) · Wtᵀ (Wt: q×p), for small q
//   add_outer(d, n, m, a, k, G):           G (m×k) += dᵀ (m×n) · a (n×k)
//
// rows_times and add_outer accumulate every output element in a register over the p inputs (n
// rows) in order, one multiply-add at a time: the same sums in the same order whatever the batch,
// the thread count or the vector width, so the AVX2 and AVX-512 builds agree to the bit.
// rows_dot sums eight lanes of products, then the lanes in a fixed order, at every width.
//
// Nothing here may call an inline function or template of another header (std::min…): the
// linker keeps one copy of those for all units, perhaps one built for AVX-512.
#include <cstddef>
#include <cstring>

#ifndef SD_MLP_VECTOR_FLOATS
#define SD_MLP_VECTOR_FLOATS 8
#endif

namespace kernels_detail {

typedef float v8 __attribute__((vector_size(32)));
#if SD_MLP_VECTOR_FLOATS == 16
typedef float vw __attribute__((vector_size(64)));
constexpr int kRows = 4;  // rows sharing each load of M: 16 accumulators of 32 registers
#else
typedef v8 vw;
constexpr int kRows = 2;  // 8 accumulators of 16 registers
#endif

template <class V>
constexpr std::size_t lanes = sizeof(V) / sizeof(float);
template <class V>
inline V load(const float* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
inline void store(float* p, V v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V>
inline V splat(float x) {  // (written out: a loop over the lanes becomes lane-by-lane inserts)
  if constexpr (lanes<V> == 8)
    return V{x, x, x, x, x, x, x, x};
  else
    return V{x, x, x, x, x, x, x, x, x, x, x, x, x, x, x, x};
}
// s + x·y, fused where the unit has FMA (as the vector sums are, by -ffp-contract=fast): the
// compiler would otherwise vectorize the products of a scalar loop and add them unfused.
inline float madd(float s, float x, float y) {
#if defined(__FMA__)
  return __builtin_fmaf(x, y, s);
#else
  return s + x * y;
#endif
}

// Keeps a loaded vector in a register for all the rows that use it (else the compiler folds the
// load into each multiply-add).
template <class V>
inline void in_register(V& v) {
#if defined(__AVX512F__)
  asm("" : "+v"(v));
#elif defined(__AVX__)
  asm("" : "+x"(v));
#else
  (void)v;
#endif
}

// Rows [0, R) of out (ldo apart), columns [c0, c0 + C·|V|), over the p inputs (in rows p apart).
template <class V, int R, int C>
inline void rows_block(const float* in, std::size_t p, const float* M, std::size_t ldm, std::size_t c0, float* out,
                       std::size_t ldo) {
  V acc[R][C];
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) acc[r][c] = splat<V>(0.0f);
  for (std::size_t j = 0; j < p; ++j) {
    V w[C];
    for (int c = 0; c < C; ++c) {
      w[c] = load<V>(M + j * ldm + c0 + lanes<V> * c);
      if (R > 1) in_register(w[c]);
    }
    for (int r = 0; r < R; ++r) {
      const V x = splat<V>(in[r * p + j]);
      for (int c = 0; c < C; ++c) acc[r][c] += x * w[c];
    }
  }
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) store(out + r * ldo + c0 + lanes<V> * c, acc[r][c]);
}

// Rows [0, R) of out, all q columns: blocks of four vectors, then single vectors, then eight
// lanes, then one column at a time.
template <int R>
inline void row_group(const float* in, std::size_t p, const float* M, std::size_t ldm, std::size_t q, float* out) {
  constexpr std::size_t W = lanes<vw>;
  std::size_t c0 = 0;
  for (; c0 + 4 * W <= q; c0 += 4 * W) rows_block<vw, R, 4>(in, p, M, ldm, c0, out, q);
  for (; c0 + W <= q; c0 += W) rows_block<vw, R, 1>(in, p, M, ldm, c0, out, q);
  if (W > 8)
    for (; c0 + 8 <= q; c0 += 8) rows_block<v8, R, 1>(in, p, M, ldm, c0, out, q);
  for (; c0 < q; ++c0)
    for (int r = 0; r < R; ++r) {
      float s = 0;
      for (std::size_t j = 0; j < p; ++j) s = madd(s, in[r * p + j], M[j * ldm + c0]);
      out[r * q + c0] = s;
    }
}

inline void rows_times(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t ldm, std::size_t q,
                       float* out) {
  std::size_t i = 0;
  for (; i + kRows <= n; i += kRows) row_group<kRows>(in + i * p, p, M, ldm, q, out + i * q);
  for (; i < n; ++i) row_group<1>(in + i * p, p, M, ldm, q, out + i * q);
}

// Each output: eight lanes of products over the inputs, summed pairwise, then the last p % 8.
inline void rows_dot(const float* in, std::size_t n, std::size_t p, const float* Wt, std::size_t q, float* out) {
  for (std::size_t i = 0; i < n; ++i) {
    const float* x = in + i * p;
    for (std::size_t c = 0; c < q; ++c) {
      const float* w = Wt + c * p;
      v8 acc = splat<v8>(0.0f);
      std::size_t j = 0;
      for (; j + 8 <= p; j += 8) acc += load<v8>(x + j) * load<v8>(w + j);
      float s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
      for (; j < p; ++j) s = madd(s, x[j], w[j]);
      out[i * q + c] = s;
    }
  }
}

// G rows [r, r + R), columns [c0, c0 + C·|V|), over rows [0, n) of d and a.
template <class V, int C, int R>
inline void outer_block(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, std::size_t r,
                        std::size_t c0, float* G) {
  V acc[R][C];
  for (int s = 0; s < R; ++s)
    for (int c = 0; c < C; ++c) acc[s][c] = load<V>(G + (r + s) * k + c0 + lanes<V> * c);
  for (std::size_t i = 0; i < n; ++i) {
    V x[C];
    for (int c = 0; c < C; ++c) x[c] = load<V>(a + i * k + c0 + lanes<V> * c);
    for (int s = 0; s < R; ++s) {
      const V w = splat<V>(d[i * m + r + s]);
      for (int c = 0; c < C; ++c) acc[s][c] += w * x[c];
    }
  }
  for (int s = 0; s < R; ++s)
    for (int c = 0; c < C; ++c) store(G + (r + s) * k + c0 + lanes<V> * c, acc[s][c]);
}

template <class V, int C>
inline void outer_columns(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, std::size_t c0,
                          float* G) {
  std::size_t r = 0;
  for (; r + kRows <= m; r += kRows) outer_block<V, C, kRows>(d, n, m, a, k, r, c0, G);
  for (; r < m; ++r) outer_block<V, C, 1>(d, n, m, a, k, r, c0, G);
}

// In chunks of rows, so that a chunk of d and a stays in the first-level cache while every block
// of G passes over it (each element of G still gets its terms in row order).
inline void add_outer(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G) {
  constexpr std::size_t W = lanes<vw>, kChunk = 64;
  for (std::size_t i0 = 0; i0 < n; i0 += kChunk) {
    const std::size_t rows = n - i0 < kChunk ? n - i0 : kChunk;
    const float* dc = d + i0 * m;
    const float* ac = a + i0 * k;
    std::size_t c0 = 0;
    for (; c0 + 4 * W <= k; c0 += 4 * W) outer_columns<vw, 4>(dc, rows, m, ac, k, c0, G);
    for (; c0 + W <= k; c0 += W) outer_columns<vw, 1>(dc, rows, m, ac, k, c0, G);
    if (W > 8)
      for (; c0 + 8 <= k; c0 += 8) outer_columns<v8, 1>(dc, rows, m, ac, k, c0, G);
    for (; c0 < k; ++c0)  // the last k % 8 columns
      for (std::size_t r = 0; r < m; ++r) {
        float s = G[r * k + c0];
        for (std::size_t i = 0; i < rows; ++i) s = madd(s, dc[i * m + r], ac[i * k + c0]);
        G[r * k + c0] = s;
      }
  }
}

}  // namespace kernels_detail
