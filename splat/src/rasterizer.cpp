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
#include "raster_scratch.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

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

}  // namespace

namespace {
bool cpu_has(SimdLevel level) {
  switch (level) {
    case SimdLevel::Sse2: return true;
#if defined(__clang__) && __clang_major__ < 16
    // Clang before 16 knows no micro-architecture levels here: their features one by one.
    case SimdLevel::Avx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
             __builtin_cpu_supports("bmi2");  // (F16C and MOVBE cannot be asked for; every AVX2 CPU has them)
    case SimdLevel::Avx512:
      return cpu_has(SimdLevel::Avx2) && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
#else
    case SimdLevel::Avx2: return __builtin_cpu_supports("x86-64-v3");  // AVX2, FMA, BMI1/2, …
    case SimdLevel::Avx512: return __builtin_cpu_supports("x86-64-v4");  // AVX-512 F, BW, CD, DQ, VL
#endif
    case SimdLevel::Auto: return true;
  }
  return false;
}

RasterTileFn select_kernel(SimdLevel level) {
  if (level == SimdLevel::Auto)
    level = cpu_has(SimdLevel::Avx512) ? SimdLevel::Avx512 : cpu_has(SimdLevel::Avx2) ? SimdLevel::Avx2 : SimdLevel::Sse2;
  if (!cpu_has(level)) throw InvalidInput("render: this CPU does not support the requested SIMD level");
  switch (level) {
    case SimdLevel::Avx512: return raster_tile_avx512;
    case SimdLevel::Avx2: return raster_tile_avx2;
    default: return raster_tile_sse2;
  }
}
}  // namespace

bool simd_supported(SimdLevel level) { return cpu_has(level); }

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

namespace detail {

void prepare_tiles(const Gaussians& g, const View& v, const RasterOptions& o, Rasterizer::Scratch& sc, RenderStats& stats) {
  if (g.sh.rows() != g.size() || g.sh.cols() < 3 * g.sh_coeffs()) throw InvalidInput("render: inconsistent SH array");
  const int degree = std::clamp(std::min(g.sh_degree, o.sh_degree), 0, 3);
  const std::size_t N = static_cast<std::size_t>(g.size());
  stats = RenderStats{};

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
  stats.preprocess_ms = ms_since(t0);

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
  stats.visible = M;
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
  sc.bchunks = bchunks;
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
  stats.tile_entries = entries;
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
  stats.sort_ms = ms_since(t0);
}

}  // namespace detail

namespace {

void render_impl(const Gaussians& g, const Camera& cam, const RasterOptions& o, RenderResult& res,
                 Rasterizer::Scratch& sc) {
  const View v = make_view(cam);
  res.width = v.W;
  res.height = v.H;
  const std::size_t P = static_cast<std::size_t>(v.W) * v.H;
  res.rgb.resize(3 * P);
  res.alpha.resize(P);
  res.depth.resize(P);
  res.contributors.resize(P);
  prepare_tiles(g, v, o, sc, res.stats);
  const int ntiles = v.tiles_x * v.tiles_y;
  const std::size_t bchunks = sc.bchunks;

  // 3. Rasterize tiles.
  const auto t0 = Clock::now();
  const TileOut out{res.rgb.data(), res.alpha.data(), res.depth.data(), res.contributors.data(), o.background.data()};
  sc.counters.assign(ntiles, TileCounters{});
  const RasterTileFn kernel = select_kernel(o.simd);
  tbb::parallel_for(tbb::blocked_range<int>(0, ntiles, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t != r.end(); ++t) {
      const std::size_t b = sc.offsets[static_cast<std::size_t>(t) * bchunks];
      const std::size_t e = sc.offsets[static_cast<std::size_t>(t + 1) * bchunks];
      kernel(t % v.tiles_x, t / v.tiles_x, v, sc.sorted.data(), sc.lists.data() + b, e - b, out, sc.counters[t]);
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
