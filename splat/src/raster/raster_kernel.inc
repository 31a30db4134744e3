// The tile blending kernel (see rasterizer.cpp for the phases around it). Included by
// raster_sse2.cpp, raster_avx2.cpp and raster_avx512.cpp, each compiled for its instruction set
// and defining SD_KERNEL_NAME; the lane count follows from the target macros of that file.
#include <immintrin.h>
#include <sd/splat/fast_exp.h>

#include <cstring>

#include "raster_types.h"

namespace sd::detail {
namespace {

#if defined(__AVX512F__)
constexpr int kLanes = 16;
#elif defined(__AVX__)
constexpr int kLanes = 8;
#else
constexpr int kLanes = 4;
#endif
typedef float vfloat __attribute__((vector_size(4 * kLanes)));
typedef std::int32_t vint __attribute__((vector_size(4 * kLanes)));
constexpr int kGroups = kTile / kLanes;  // register-wide groups per tile row

// Internal-linkage helpers instead of std::min/max (see raster_types.h on inline functions).
inline int imin(int a, int b) { return a < b ? a : b; }
inline int imax(int a, int b) { return a > b ? a : b; }

// floor/ceil to int without a libm call (SSE2 has no round instruction).
inline int ifloor(float x) {
  const int i = static_cast<int>(x);
  return i - (static_cast<float>(i) > x);
}
inline int iceil(float x) {
  const int i = static_cast<int>(x);
  return i + (static_cast<float>(i) < x);
}

// Number of set lanes of a comparison mask.
__attribute__((always_inline)) inline int lane_count(vint m) {
#if defined(__AVX512F__)
  return __builtin_popcount(_mm512_cmplt_epi32_mask(reinterpret_cast<__m512i>(m), _mm512_setzero_si512()));
#elif defined(__AVX__)
  return __builtin_popcount(_mm256_movemask_ps(reinterpret_cast<__m256>(m)));
#else
  return __builtin_popcount(_mm_movemask_ps(reinterpret_cast<__m128>(m)));
#endif
}

// Blending state of one register-wide group of pixels in a tile row. Interleaved (rather than
// one array per quantity) so the loads and stores of a group share cache lines and no two
// arrays alias at 4 KiB strides.
struct alignas(64) PixelGroup {
  vfloat T, Cr, Cg, Cb, D, N;
  vint done;
};

}  // namespace

void SD_KERNEL_NAME(int tx, int ty, const View& v, const Splat2D* splats, const std::uint32_t* list, std::size_t count,
                    const TileOut& out, TileCounters& counters) {
  const int x_base = tx * kTile, y_base = ty * kTile;
  const int rows = imin(kTile, v.H - y_base), cols = imin(kTile, v.W - x_base);
  PixelGroup st[kTile * kGroups];
  int row_left[kTile];  // pixels of each row still blending
  vfloat lane_x[kGroups];
  for (int gi = 0; gi < kGroups; ++gi)
    for (int k = 0; k < kLanes; ++k) lane_x[gi][k] = static_cast<float>(x_base + gi * kLanes + k);
  int pixels_left = rows * cols;
  const vfloat one = vfloat{} + 1.0f, zero = vfloat{};
  for (int r = 0; r < kTile; ++r) {
    row_left[r] = r < rows ? cols : 0;
    for (int gi = 0; gi < kGroups; ++gi) {
      PixelGroup& q = st[r * kGroups + gi];
      q.T = one;
      q.Cr = q.Cg = q.Cb = q.D = q.N = zero;
      for (int k = 0; k < kLanes; ++k) q.done[k] = (r < rows && gi * kLanes + k < cols) ? 0 : -1;  // outside the image
    }
  }
  std::uint64_t evaluated = 0;
  for (std::size_t n = 0; n < count && pixels_left > 0; ++n) {
    // Tile lists are in depth order, so their splats are scattered in memory: fetch ahead.
    if (n + 16 < count) __builtin_prefetch(&splats[list[n + 16]]);
    const Splat2D& s = splats[list[n]];
    // Rows and columns where this Gaussian can pass α ≥ 1/255.
    const int r0 = imax(0, ifloor(s.my - s.ey) - y_base);
    const int r1 = imin(rows - 1, iceil(s.my + s.ey) - y_base);
    const int c0 = imax(0, ifloor(s.mx - s.ex) - x_base);
    const int c1 = imin(cols - 1, iceil(s.mx + s.ex) - x_base);
    if (r0 > r1 || c0 > c1) continue;
    const float inv_a = 1.0f / s.ca;
    for (int r = r0; r <= r1; ++r) {
      if (row_left[r] == 0) continue;
      const float dy = s.my - static_cast<float>(y_base + r);
      const float ccdy2 = s.cc * dy * dy;
      int g0 = 0, g1 = kGroups - 1;
      {
        // Columns of this row inside the ellipse ½ dᵀ conic d ≤ tau, with a pixel of margin:
        // ca·dx² + 2·cb·dy·dx + (cc·dy² − 2·tau) ≤ 0, and pixel x = mx − dx. Rows whose span
        // misses the tile's columns are skipped (with one group per row, that is the only use).
        const float disc = s.cb * s.cb * dy * dy - s.ca * (ccdy2 - 2.0f * s.tau);
        if (disc < 0.0f) continue;
        const float root = __builtin_sqrtf(disc);
        const int rc0 = imax(c0, ifloor(s.mx - (-s.cb * dy + root) * inv_a) - 1 - x_base);
        const int rc1 = imin(c1, iceil(s.mx - (-s.cb * dy - root) * inv_a) + 1 - x_base);
        if (rc0 > rc1) continue;
        if constexpr (kGroups > 1) {
          g0 = rc0 / kLanes;
          g1 = rc1 / kLanes;
        }
      }
      for (int gi = g0; gi <= g1; ++gi) {
        PixelGroup& q = st[r * kGroups + gi];
        const vfloat dx = s.mx - lane_x[gi];
        const vfloat power = -0.5f * (s.ca * dx * dx + ccdy2) - s.cb * dx * dy;
        vfloat alpha = s.opacity * fast_exp_v<vfloat, vint>(power);
        alpha = alpha < 0.99f ? alpha : 0.99f;
        const vint valid = (power <= 0.0f) & (alpha >= 1.0f / 255.0f) & ~q.done;
        const vfloat t = q.T;
        const vfloat test_T = t * (one - alpha);
        const vint fin = valid & (test_T < 0.0001f);
        const vint add = valid & ~fin;
        // Zero the alpha of lanes that do not blend before the products, so no lane computes
        // with tiny (denormal) values; blending lanes round exactly as the reference.
        const vfloat a = add ? alpha : zero;
        q.Cr += s.r * a * t;
        q.Cg += s.g * a * t;
        q.Cb += s.b * a * t;
        q.D += s.z * (a * t);
        q.N += add ? one : zero;
        q.T = add ? test_T : t;
        q.done |= fin;
        const int newly_done = lane_count(fin);
        row_left[r] -= newly_done;
        pixels_left -= newly_done;
      }
      evaluated += static_cast<std::uint64_t>(g1 - g0 + 1) * kLanes;
    }
  }
  std::uint64_t blended = 0;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const PixelGroup& q = st[r * kGroups + c / kLanes];
      const int k = c % kLanes;
      const std::size_t p = static_cast<std::size_t>(y_base + r) * v.W + (x_base + c);
      const float t = q.T[k];
      out.rgb[3 * p + 0] = q.Cr[k] + t * out.background[0];
      out.rgb[3 * p + 1] = q.Cg[k] + t * out.background[1];
      out.rgb[3 * p + 2] = q.Cb[k] + t * out.background[2];
      out.alpha[p] = 1.0f - t;
      out.depth[p] = t < 1.0f ? q.D[k] / (1.0f - t) : 0.0f;
      out.contrib[p] = static_cast<std::uint32_t>(q.N[k]);
      blended += static_cast<std::uint64_t>(q.N[k]);
    }
  counters.blended = blended;
  counters.evaluated = evaluated;
}

namespace {
typedef double vdouble __attribute__((vector_size(8 * kLanes)));
typedef std::int64_t vlong __attribute__((vector_size(8 * kLanes)));

// Transmittance state of one register-wide group for the backward pass.
struct alignas(64) TGroup {
  vfloat T;
  vint done;
};

// One walk over a tile's list in the forward kernel's order and arithmetic (transmittance only).
// With kGrad, each blend whose α is below the 0.99 clamp adds its g·∂α_p/∂(mx, my, ca, cb, cc, o)
// — ∂α_p/∂a_i = T_p/(1 − a_i), ∂a_i/∂power = a_i, ∂a_i/∂o = a_i/o, with T_p the pixel's final
// transmittance Tf and g its dL/dα — in double, per entry n, to eg[6·slots[n] ..].
template <bool kGrad>
__attribute__((always_inline)) inline void walk_tile(int x_base, int y_base, int rows, int cols, const Splat2D* splats,
                                                     const std::uint32_t* list, std::size_t count, TGroup* st,
                                                     const vfloat* lane_x, const vdouble* gT, const vdouble* lane_xd,
                                                     const std::uint32_t* slots, double* eg) {
  int row_left[kTile];
  int pixels_left = rows * cols;
  const vfloat one = vfloat{} + 1.0f;
  for (int r = 0; r < kTile; ++r) {
    row_left[r] = r < rows ? cols : 0;
    for (int gi = 0; gi < kGroups; ++gi) {
      TGroup& q = st[r * kGroups + gi];
      q.T = one;
      for (int k = 0; k < kLanes; ++k) q.done[k] = (r < rows && gi * kLanes + k < cols) ? 0 : -1;
    }
  }
  for (std::size_t n = 0; n < count && pixels_left > 0; ++n) {
    if (n + 16 < count) __builtin_prefetch(&splats[list[n + 16]]);
    const Splat2D& s = splats[list[n]];
    const int r0 = imax(0, ifloor(s.my - s.ey) - y_base);
    const int r1 = imin(rows - 1, iceil(s.my + s.ey) - y_base);
    const int c0 = imax(0, ifloor(s.mx - s.ex) - x_base);
    const int c1 = imin(cols - 1, iceil(s.mx + s.ex) - x_base);
    if (r0 > r1 || c0 > c1) continue;
    const float inv_a = 1.0f / s.ca;
    // Σ over the blends of w, ddy·w, ddy²·w, w·ddx, ddy·w·ddx, w·ddx² (w = g·∂α_p/∂power), per
    // lane; the six partials are these combined once per entry (ddy is a row's, the conic's
    // entries the entry's): fewer operations per blend than the partials themselves.
    vdouble sw = {}, swy = {}, swyy = {}, swx = {}, swxy = {}, swxx = {};
    for (int r = r0; r <= r1; ++r) {
      if (row_left[r] == 0) continue;
      const float dy = s.my - static_cast<float>(y_base + r);
      const float ccdy2 = s.cc * dy * dy;
      int g0 = 0, g1 = kGroups - 1;
      {
        const float disc = s.cb * s.cb * dy * dy - s.ca * (ccdy2 - 2.0f * s.tau);
        if (disc < 0.0f) continue;
        const float root = __builtin_sqrtf(disc);
        const int rc0 = imax(c0, ifloor(s.mx - (-s.cb * dy + root) * inv_a) - 1 - x_base);
        const int rc1 = imin(c1, iceil(s.mx - (-s.cb * dy - root) * inv_a) + 1 - x_base);
        if (rc0 > rc1) continue;
        if constexpr (kGroups > 1) {
          g0 = rc0 / kLanes;
          g1 = rc1 / kLanes;
        }
      }
      [[maybe_unused]] const double ddy = static_cast<double>(s.my) - static_cast<double>(y_base + r);
      [[maybe_unused]] const double ddy2 = ddy * ddy;
      for (int gi = g0; gi <= g1; ++gi) {
        TGroup& q = st[r * kGroups + gi];
        const vfloat dx = s.mx - lane_x[gi];
        const vfloat power = -0.5f * (s.ca * dx * dx + ccdy2) - s.cb * dx * dy;
        const vfloat raw = s.opacity * fast_exp_v<vfloat, vint>(power);
        const vfloat alpha = raw < 0.99f ? raw : 0.99f;
        const vint valid = (power <= 0.0f) & (alpha >= 1.0f / 255.0f) & ~q.done;
        const vfloat t = q.T;
        const vfloat test_T = t * (one - alpha);
        const vint fin = valid & (test_T < 0.0001f);
        const vint add = valid & ~fin;
        q.T = add ? test_T : t;
        q.done |= fin;
        const int newly_done = lane_count(fin);
        row_left[r] -= newly_done;
        pixels_left -= newly_done;
        if constexpr (kGrad) {
          const vint use = add & (raw < 0.99f);
          if (!lane_count(use)) continue;
          const vlong m = __builtin_convertvector(use, vlong);
          const vdouble a = __builtin_convertvector(alpha, vdouble);
          const vdouble w0 = gT[r * kGroups + gi] / (1.0 - a) * a;
          // (A bit mask, not `m ? w0 : 0`: GCC turned that select into a branch per lane.)
          const vdouble w = reinterpret_cast<vdouble>(m & reinterpret_cast<vlong>(w0));
          const vdouble ddx = static_cast<double>(s.mx) - lane_xd[gi];
          const vdouble wx = w * ddx;
          sw += w, swy += ddy * w, swyy += ddy2 * w;
          swx += wx, swxy += ddy * wx, swxx += wx * ddx;
        }
      }
    }
    if constexpr (kGrad) {
      double S[6] = {0, 0, 0, 0, 0, 0};  // sw, swy, swyy, swx, swxy, swxx over the lanes
      for (int l = 0; l < kLanes; ++l)
        S[0] += sw[l], S[1] += swy[l], S[2] += swyy[l], S[3] += swx[l], S[4] += swxy[l], S[5] += swxx[l];
      // ∂power/∂(mx, my, ca, cb, cc) = −(ca·dx + cb·dy, cb·dx + cc·dy, dx²/2, dx·dy, dy²/2); ∂a/∂o = a/o.
      const double ca = s.ca, cb = s.cb, cc = s.cc;
      double* out = eg + 6 * static_cast<std::size_t>(slots[n]);
      out[0] = -(ca * S[3] + cb * S[1]);
      out[1] = -(cb * S[3] + cc * S[1]);
      out[2] = -0.5 * S[5];
      out[3] = -S[4];
      out[4] = -0.5 * S[2];
      out[5] = S[0] / static_cast<double>(s.opacity);
    }
  }
}
}  // namespace

void SD_BACKWARD_NAME(int tx, int ty, const View& v, const Splat2D* splats, const std::uint32_t* list,
                      std::size_t count, const std::uint32_t* slots, const float* dl_dalpha, double* eg, float* alpha) {
  const int x_base = tx * kTile, y_base = ty * kTile;
  const int rows = imin(kTile, v.H - y_base), cols = imin(kTile, v.W - x_base);
  TGroup st[kTile * kGroups];
  vfloat lane_x[kGroups];
  vdouble lane_xd[kGroups], gT[kTile * kGroups];
  for (int gi = 0; gi < kGroups; ++gi)
    for (int k = 0; k < kLanes; ++k) lane_x[gi][k] = static_cast<float>(x_base + gi * kLanes + k);
  for (int gi = 0; gi < kGroups; ++gi) lane_xd[gi] = __builtin_convertvector(lane_x[gi], vdouble);
  // Pass 1: every pixel's final transmittance. Pass 2: the same walk, differentiated.
  walk_tile<false>(x_base, y_base, rows, cols, splats, list, count, st, lane_x, nullptr, nullptr, nullptr, nullptr);
  for (int r = 0; r < kTile; ++r)
    for (int gi = 0; gi < kGroups; ++gi) {
      const vfloat Tf = st[r * kGroups + gi].T;
      vfloat g = {};
      for (int k = 0; k < kLanes; ++k) {
        const int c = gi * kLanes + k;
        const bool in = r < rows && c < cols;
        const std::size_t p = static_cast<std::size_t>(y_base + r) * v.W + (x_base + c);
        g[k] = in ? dl_dalpha[p] : 0.0f;
        if (in && alpha) alpha[p] = 1.0f - Tf[k];
      }
      gT[r * kGroups + gi] = __builtin_convertvector(g, vdouble) * __builtin_convertvector(Tf, vdouble);
    }
  walk_tile<true>(x_base, y_base, rows, cols, splats, list, count, st, lane_x, gT, lane_xd, slots, eg);
}

}  // namespace sd::detail
