// Fast tiled rasterizer. Three phases, all deterministic for any thread count:
//  1. preprocess (parallel over Gaussians): projection, EWA covariance, conic, radius, tile
//     rectangle, SH colour (projection.h, shared with the reference renderer).
//  2. binning: stable LSD radix sort of the visible Gaussians by depth bits (ties keep index
//     order, as the reference's radix sort of (tile | depth) keys does), then per-tile lists
//     filled in that order (parallel over chunks of the sorted list, counts then offsets).
//  3. rasterization (parallel over tiles): a tile's pixel state lives in small arrays and is
//     updated one register-wide group of a row at a time; a Gaussian only visits the rows and
//     groups where o·exp(power) can reach 1/255 — the reference skips the other pixels too, so
//     the image is the same.
#include <sd/core/error.h>
#include <sd/splat/fast_exp.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/sh.h>

#include "projection.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <immintrin.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <optional>

namespace sd {

namespace {

using namespace sd::detail;
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// floor/ceil to int without a libm call (SSE2 has no round instruction).
inline int ifloor(float x) {
  const int i = static_cast<int>(x);
  return i - (static_cast<float>(i) > x);
}
inline int iceil(float x) {
  const int i = static_cast<int>(x);
  return i + (static_cast<float>(i) < x);
}

constexpr int kGroups = kTile / kLanes;

// Number of set lanes of a comparison mask.
__attribute__((always_inline)) inline int lane_count(vint m) {
#if defined(__AVX512F__)
  return __builtin_popcount(_mm512_movepi32_mask(reinterpret_cast<__m512i>(m)));
#elif defined(__AVX__)
  return __builtin_popcount(_mm256_movemask_ps(reinterpret_cast<__m256>(m)));
#else
  return __builtin_popcount(_mm_movemask_ps(reinterpret_cast<__m128>(m)));
#endif
}  // register-wide groups per tile row
constexpr int kPix = kTile * kTile;

// Stable LSD radix sort of (key, value) pairs, 4 passes of 8 bits; tmp arrays are scratch.
void radix_sort(std::vector<std::uint32_t>& keys, std::vector<std::uint32_t>& vals, std::vector<std::uint32_t>& k2,
                std::vector<std::uint32_t>& v2) {
  const std::size_t n = keys.size();
  k2.resize(n);
  v2.resize(n);
  for (int shift = 0; shift < 32; shift += 8) {
    std::size_t count[257] = {0};
    for (std::size_t i = 0; i < n; ++i) ++count[((keys[i] >> shift) & 0xFF) + 1];
    if (count[1 + ((keys[0] >> shift) & 0xFF)] == n) continue;  // one digit value: pass is a no-op
    for (int d = 0; d < 256; ++d) count[d + 1] += count[d];
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t pos = count[(keys[i] >> shift) & 0xFF]++;
      k2[pos] = keys[i];
      v2[pos] = vals[i];
    }
    keys.swap(k2);
    vals.swap(v2);
  }
}

struct TileOut {
  float* rgb;
  float* alpha;
  float* depth;
  std::uint32_t* contrib;
};

struct TileCounters {
  std::uint64_t blended = 0, evaluated = 0;
};

// Blending state of one register-wide group of pixels in a tile row. Interleaved (rather than
// one array per quantity) so the loads and stores of a group share cache lines and no two
// arrays alias at 4 KiB strides.
struct alignas(64) PixelGroup {
  vfloat T, Cr, Cg, Cb, D, N;
  vint done;
};

void raster_tile(int tx, int ty, const View& v, const Splat2D* splats, const std::uint32_t* list, std::size_t count,
                 const RasterOptions& o, const TileOut& out, TileCounters& counters) {
  const int x_base = tx * kTile, y_base = ty * kTile;
  const int rows = std::min(kTile, v.H - y_base), cols = std::min(kTile, v.W - x_base);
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
    const int r0 = std::max(0, ifloor(s.my - s.ey) - y_base);
    const int r1 = std::min(rows - 1, iceil(s.my + s.ey) - y_base);
    const int c0 = std::max(0, ifloor(s.mx - s.ex) - x_base);
    const int c1 = std::min(cols - 1, iceil(s.mx + s.ex) - x_base);
    if (r0 > r1 || c0 > c1) continue;
    [[maybe_unused]] const float inv_a = 1.0f / s.ca;
    for (int r = r0; r <= r1; ++r) {
      if (row_left[r] == 0) continue;
      const float dy = s.my - static_cast<float>(y_base + r);
      const float ccdy2 = s.cc * dy * dy;
      int g0 = 0, g1 = kGroups - 1;
      if constexpr (kGroups > 1) {
        // Columns of this row inside the ellipse ½ dᵀ conic d ≤ tau, with a pixel of margin:
        // ca·dx² + 2·cb·dy·dx + (cc·dy² − 2·tau) ≤ 0, and pixel x = mx − dx.
        const float disc = s.cb * s.cb * dy * dy - s.ca * (ccdy2 - 2.0f * s.tau);
        if (disc < 0.0f) continue;
        const float root = std::sqrt(disc);
        const int rc0 = std::max(c0, ifloor(s.mx - (-s.cb * dy + root) * inv_a) - 1 - x_base);
        const int rc1 = std::min(c1, iceil(s.mx - (-s.cb * dy - root) * inv_a) + 1 - x_base);
        if (rc0 > rc1) continue;
        g0 = rc0 / kLanes;
        g1 = rc1 / kLanes;
      }
      for (int gi = g0; gi <= g1; ++gi) {
        PixelGroup& q = st[r * kGroups + gi];
        const vfloat dx = s.mx - lane_x[gi];
        const vfloat power = -0.5f * (s.ca * dx * dx + ccdy2) - s.cb * dx * dy;
        vfloat alpha = s.opacity * fast_exp(power);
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
      out.rgb[3 * p + 0] = q.Cr[k] + t * o.background[0];
      out.rgb[3 * p + 1] = q.Cg[k] + t * o.background[1];
      out.rgb[3 * p + 2] = q.Cb[k] + t * o.background[2];
      out.alpha[p] = 1.0f - t;
      out.depth[p] = t < 1.0f ? q.D[k] / (1.0f - t) : 0.0f;
      out.contrib[p] = static_cast<std::uint32_t>(q.N[k]);
      blended += static_cast<std::uint64_t>(q.N[k]);
    }
  counters.blended = blended;
  counters.evaluated = evaluated;
}

}  // namespace

struct Rasterizer::Scratch {
  std::vector<Splat2D> splat, sorted;
  std::vector<std::int32_t> rect, sorted_rect;
  std::vector<std::uint32_t> key, keys, order, k2, v2, counts, lists;
  std::vector<std::size_t> chunk_visible, offsets;
  std::vector<TileCounters> counters;
  std::optional<tbb::task_arena> arena;
  int arena_threads = 0;
};

Rasterizer::Rasterizer() : scratch_(std::make_unique<Scratch>()) {}
Rasterizer::~Rasterizer() = default;

namespace {
void render_impl(const Gaussians& g, const Camera& cam, const RasterOptions& o, RenderResult& res,
                 Rasterizer::Scratch& sc);
}

void Rasterizer::render(const Gaussians& g, const Camera& cam, const RasterOptions& o, RenderResult& out) {
  Scratch& sc = *scratch_;
  if (o.threads > 0) {
    if (!sc.arena || sc.arena_threads != o.threads) {
      sc.arena.emplace(o.threads);
      sc.arena_threads = o.threads;
    }
    sc.arena->execute([&] { render_impl(g, cam, o, out, sc); });
  } else {
    render_impl(g, cam, o, out, sc);
  }
}

RenderResult render(const Gaussians& g, const Camera& cam, const RasterOptions& o) {
  Rasterizer r;
  RenderResult out;
  r.render(g, cam, o, out);
  return out;
}

namespace {

void render_impl(const Gaussians& g, const Camera& cam, const RasterOptions& o, RenderResult& res,
                 Rasterizer::Scratch& sc) {
  const View v = make_view(cam);
  if (g.sh.rows() != g.size() || g.sh.cols() < 3 * g.sh_coeffs()) throw InvalidInput("render: inconsistent SH array");
  const int degree = std::clamp(std::min(g.sh_degree, o.sh_degree), 0, 3);
  const std::size_t N = static_cast<std::size_t>(g.size());
  res.width = v.W;
  res.height = v.H;
  res.stats = RenderStats{};
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  res.rgb.resize(3 * P);
  res.alpha.resize(P);
  res.depth.resize(P);
  res.contributors.resize(P);

  // 1. Preprocess, and count the visible Gaussians per chunk.
  auto t0 = Clock::now();
  sc.splat.resize(N);
  sc.rect.resize(4 * N);
  sc.key.resize(N);
  constexpr std::size_t kChunk = 16384;
  const std::size_t nchunks = (N + kChunk - 1) / kChunk;
  sc.chunk_visible.assign(nchunks + 1, 0);
  tbb::parallel_for(std::size_t(0), nchunks, [&](std::size_t c) {
    std::size_t vis = 0;
    for (std::size_t i = c * kChunk; i < std::min(N, (c + 1) * kChunk); ++i) {
      preprocess_one(g, static_cast<Eigen::Index>(i), v, o, degree, sc.splat[i], &sc.rect[4 * i], sc.key[i]);
      vis += sc.rect[4 * i + 2] > sc.rect[4 * i] && sc.rect[4 * i + 3] > sc.rect[4 * i + 1];
    }
    sc.chunk_visible[c + 1] = vis;
  });
  for (std::size_t c = 0; c < nchunks; ++c) sc.chunk_visible[c + 1] += sc.chunk_visible[c];
  const std::size_t M = nchunks ? sc.chunk_visible[nchunks] : 0;
  res.stats.preprocess_ms = ms_since(t0);

  // 2. Sort the visible Gaussians by depth (stable: ties by index); gather them in that order.
  t0 = Clock::now();
  sc.keys.resize(M);
  sc.order.resize(M);
  tbb::parallel_for(std::size_t(0), nchunks, [&](std::size_t c) {
    std::size_t w = sc.chunk_visible[c];
    for (std::size_t i = c * kChunk; i < std::min(N, (c + 1) * kChunk); ++i) {
      const std::int32_t* rc = &sc.rect[4 * i];
      if (rc[2] > rc[0] && rc[3] > rc[1]) {
        sc.keys[w] = sc.key[i];
        sc.order[w++] = static_cast<std::uint32_t>(i);
      }
    }
  });
  if (M) radix_sort(sc.keys, sc.order, sc.k2, sc.v2);
  res.stats.visible = M;
  sc.sorted.resize(M);
  sc.sorted_rect.resize(4 * M);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, M, 8192), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      sc.sorted[k] = sc.splat[sc.order[k]];
      std::memcpy(&sc.sorted_rect[4 * k], &sc.rect[4 * sc.order[k]], 4 * sizeof(std::int32_t));
    }
  });

  // Per-tile lists: counts per (tile, chunk of the sorted list), offsets, then fill.
  const int ntiles = v.tiles_x * v.tiles_y;
  const std::size_t bchunks = std::clamp<std::size_t>(M / 32768, 1, 64);
  sc.counts.assign(static_cast<std::size_t>(ntiles) * bchunks, 0);  // [tile][chunk]
  auto brange = [&](std::size_t c) { return std::pair(c * M / bchunks, (c + 1) * M / bchunks); };
  tbb::parallel_for(std::size_t(0), bchunks, [&](std::size_t c) {
    auto [b, e] = brange(c);
    for (std::size_t k = b; k < e; ++k) {
      const std::int32_t* rc = &sc.sorted_rect[4 * k];
      for (int y = rc[1]; y < rc[3]; ++y)
        for (int x = rc[0]; x < rc[2]; ++x) ++sc.counts[static_cast<std::size_t>(y * v.tiles_x + x) * bchunks + c];
    }
  });
  sc.offsets.resize(sc.counts.size() + 1);
  sc.offsets[0] = 0;
  for (std::size_t k = 0; k < sc.counts.size(); ++k) sc.offsets[k + 1] = sc.offsets[k] + sc.counts[k];
  const std::size_t entries = sc.offsets.back();
  res.stats.tile_entries = entries;
  sc.lists.resize(entries);
  tbb::parallel_for(std::size_t(0), bchunks, [&](std::size_t c) {
    auto [b, e] = brange(c);
    std::vector<std::size_t> cursor(ntiles);
    for (int t = 0; t < ntiles; ++t) cursor[t] = sc.offsets[static_cast<std::size_t>(t) * bchunks + c];
    for (std::size_t k = b; k < e; ++k) {
      const std::int32_t* rc = &sc.sorted_rect[4 * k];
      for (int y = rc[1]; y < rc[3]; ++y)
        for (int x = rc[0]; x < rc[2]; ++x) sc.lists[cursor[y * v.tiles_x + x]++] = static_cast<std::uint32_t>(k);
    }
  });
  res.stats.sort_ms = ms_since(t0);

  // 3. Rasterize tiles.
  t0 = Clock::now();
  const TileOut out{res.rgb.data(), res.alpha.data(), res.depth.data(), res.contributors.data()};
  sc.counters.assign(ntiles, TileCounters{});
  tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t != r.end(); ++t) {
      const std::size_t b = sc.offsets[static_cast<std::size_t>(t) * bchunks];
      const std::size_t e = sc.offsets[static_cast<std::size_t>(t + 1) * bchunks];
      raster_tile(t % v.tiles_x, t / v.tiles_x, v, sc.sorted.data(), sc.lists.data() + b, e - b, o, out, sc.counters[t]);
    }
  });
  res.stats.raster_ms = ms_since(t0);
  for (const auto& c : sc.counters) {
    res.stats.blended += c.blended;
    res.stats.evaluated += c.evaluated;
  }
  for (float a : res.alpha) res.stats.covered_pixels += a > 1.0f / 255.0f;
}

}  // namespace

Image RenderResult::rgb_image() const {
  Image img(width, height, 3);
  img.data = rgb;
  return img;
}

Image RenderResult::rgbaz_image() const {
  Image img(width, height, 5);
  const std::size_t P = static_cast<std::size_t>(width) * height;
  for (std::size_t p = 0; p < P; ++p) {
    img.data[5 * p + 0] = rgb[3 * p + 0];
    img.data[5 * p + 1] = rgb[3 * p + 1];
    img.data[5 * p + 2] = rgb[3 * p + 2];
    img.data[5 * p + 3] = alpha[p];
    img.data[5 * p + 4] = depth[p];
  }
  return img;
}

}  // namespace sd
