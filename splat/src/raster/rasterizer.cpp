// Fast tiled rasterizer. Three phases, all deterministic for any thread count:
//  1. preprocess (parallel over chunks of Gaussians): projection, EWA covariance, conic, radius,
//     tile rectangle and the 1/255 region, a register of Gaussians at a time (projection_core.inc,
//     the same floats as the scalar reference's one-lane run), then the SH colour per Gaussian.
//     Each rectangle is narrowed to the tiles the Gaussian's 1/255 ellipse reaches (TileCover):
//     the others would blend nothing there.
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
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <optional>

#include "projection.h"
#include "raster_scratch.h"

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
    case SimdLevel::Sse2:
      return true;
#if defined(__clang__) && __clang_major__ < 16
    // Clang before 16 knows no micro-architecture levels here: their features one by one.
    case SimdLevel::Avx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
             __builtin_cpu_supports("bmi2");  // (F16C and MOVBE cannot be asked for; every AVX2 CPU has them)
    case SimdLevel::Avx512:
      return cpu_has(SimdLevel::Avx2) && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
             __builtin_cpu_supports("avx512vl");
#else
    case SimdLevel::Avx2:
      return __builtin_cpu_supports("x86-64-v3");  // AVX2, FMA, BMI1/2, …
    case SimdLevel::Avx512:
      return __builtin_cpu_supports("x86-64-v4");  // AVX-512 F, BW, CD, DQ, VL
#endif
    case SimdLevel::Auto:
      return true;
  }
  return false;
}

// The per-instruction-set variant of a kernel for `level` (Auto: the widest this CPU has).
template <class Fn>
Fn pick(SimdLevel level, Fn sse2, Fn avx2, Fn avx512) {
  if (level == SimdLevel::Auto)
    level = cpu_has(SimdLevel::Avx512) ? SimdLevel::Avx512
            : cpu_has(SimdLevel::Avx2) ? SimdLevel::Avx2
                                       : SimdLevel::Sse2;
  if (!cpu_has(level)) throw InvalidInput("render: this CPU does not support the requested SIMD level");
  return level == SimdLevel::Avx512 ? avx512 : level == SimdLevel::Avx2 ? avx2 : sse2;
}

RasterTileFn select_kernel(SimdLevel level) {
  return pick(level, raster_tile_sse2, raster_tile_avx2, raster_tile_avx512);
}
ProjectFn select_projection(SimdLevel level) { return pick(level, project_sse2, project_avx2, project_avx512); }
}  // namespace

namespace detail {
BackwardTileFn select_backward_kernel(SimdLevel level) {
  return pick(level, backward_tile_sse2, backward_tile_avx2, backward_tile_avx512);
}
}  // namespace detail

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

void prepare_tiles(const Gaussians& g, const View& v, const RasterOptions& o, Rasterizer::Scratch& sc,
                   RenderStats& stats) {
  if (g.sh.rows() != g.size() || g.sh.cols() < 3 * g.sh_coeffs()) throw InvalidInput("render: inconsistent SH array");
  const int degree = std::clamp(std::min(g.sh_degree, o.sh_degree), 0, 3);
  const std::size_t N = static_cast<std::size_t>(g.size());
  stats = RenderStats{};

  // 1. Preprocess, and count the visible Gaussians per chunk.
  auto t0 = Clock::now();
  sc.splat.resize(N);
  sc.rect.resize(4 * N);
  sc.tight.resize(4 * N);
  sc.cover.resize(N);
  sc.key.resize(N);
  constexpr std::size_t kChunk = 16384;
  const std::size_t nchunks = (N + kChunk - 1) / kChunk;
  sc.chunk_visible.assign(nchunks + 1, 0);
  const ProjectFn project = select_projection(o.simd);
  const ProjectionInput pin = projection_input(g, o);
  tbb::parallel_for(std::size_t(0), nchunks, [&](std::size_t c) {
    std::size_t vis = 0;
    const std::size_t begin = c * kChunk, end = std::min(N, (c + 1) * kChunk);
    project(pin, begin, end, v, sc.splat.data(), sc.rect.data(), sc.key.data(), sc.tight.data(), sc.cover.data());
    for (std::size_t i = begin; i < end; ++i) {
      std::int32_t* rc = &sc.rect[4 * i];
      std::int32_t* tr = &sc.tight[4 * i];
      if (!(rc[2] > rc[0] && rc[3] > rc[1])) {
        tr[0] = tr[1] = tr[2] = tr[3] = 0;
        continue;
      }
      const int w = tr[2] - tr[0], h = tr[3] - tr[1];
      if (w >= 2 && h >= 2 && w * h > 4) {  // left by the projection: the ellipse per tile, here or while binning
        if (w * h > 64) {
          sc.cover[i] = ~std::uint64_t(0);
        } else {
          const TileCover tc(sc.splat[i], tr);
          std::uint64_t m = 0;
          for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
              if (tc.touches(tr[0] + x, tr[1] + y, v)) m |= std::uint64_t(1) << (y * w + x);
          sc.cover[i] = m;
        }
      }
      if (!sc.cover[i]) {  // its region reaches no pixel centre of its tiles
        tr[2] = tr[0];
        continue;
      }
      finish_splat(g, static_cast<Eigen::Index>(i), v, degree, sc.splat[i]);
      ++vis;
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
      const std::int32_t* rc = &sc.tight[4 * i];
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
  sc.sorted_cover.resize(M);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, M, 8192), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      if (k + 12 < M) {  // depth order is random order in memory: fetch ahead
        const std::uint32_t j = sc.order[k + 12];
        __builtin_prefetch(&sc.splat[j]);
        __builtin_prefetch(&sc.tight[4 * j]);
        __builtin_prefetch(&sc.cover[j]);
      }
      sc.sorted[k] = sc.splat[sc.order[k]];
      std::memcpy(&sc.sorted_rect[4 * k], &sc.tight[4 * sc.order[k]], 4 * sizeof(std::int32_t));
      sc.sorted_cover[k] = sc.cover[sc.order[k]];
    }
  });

  // Per-tile lists: counts per (tile, chunk of the sorted list), offsets, then fill.
  const int ntiles = v.tiles_x * v.tiles_y;
  // (The lists do not depend on the chunking; a few chunks per thread balance the load.)
  const std::size_t bchunks = std::clamp<std::size_t>(
      std::min<std::size_t>(M / 4096, 4 * static_cast<std::size_t>(tbb::this_task_arena::max_concurrency())), 1, 64);
  sc.bchunks = bchunks;
  if (sc.want_slots) sc.kstart.assign(M + 1, 0);
  sc.counts.assign(static_cast<std::size_t>(ntiles) * bchunks, 0);  // [chunk][tile]: no chunk shares a line
  auto for_each_tile = [&](std::size_t k, auto&& f) { for_each_listed_tile(sc, v, k, f); };
  auto brange = [&](std::size_t c) { return std::pair(c * M / bchunks, (c + 1) * M / bchunks); };
  tbb::parallel_for(std::size_t(0), bchunks, [&](std::size_t c) {
    auto [b, e] = brange(c);
    for (std::size_t k = b; k < e; ++k) {
      std::uint32_t n = 0;
      for_each_tile(k, [&](int x, int y) {
        ++sc.counts[c * static_cast<std::size_t>(ntiles) + y * v.tiles_x + x];
        ++n;
      });
      if (sc.want_slots) sc.kstart[k + 1] = n;
    }
  });
  sc.offsets.resize(sc.counts.size() + 1);
  sc.offsets[0] = 0;
  for (int t = 0; t < ntiles; ++t)  // offsets are [tile][chunk]
    for (std::size_t c = 0; c < bchunks; ++c) {
      const std::size_t k = static_cast<std::size_t>(t) * bchunks + c;
      sc.offsets[k + 1] = sc.offsets[k] + sc.counts[c * static_cast<std::size_t>(ntiles) + t];
    }
  const std::size_t entries = sc.offsets.back();
  stats.tile_entries = entries;
  sc.lists.resize(entries);
  if (sc.want_slots) {
    for (std::size_t k = 0; k < M; ++k) sc.kstart[k + 1] += sc.kstart[k];
    sc.slot_of.resize(entries);
  }
  tbb::parallel_for(std::size_t(0), bchunks, [&](std::size_t c) {
    auto [b, e] = brange(c);
    std::vector<std::size_t> cursor(ntiles);
    for (int t = 0; t < ntiles; ++t) cursor[t] = sc.offsets[static_cast<std::size_t>(t) * bchunks + c];
    for (std::size_t k = b; k < e; ++k) {
      std::uint32_t slot = sc.want_slots ? sc.kstart[k] : 0;
      for_each_tile(k, [&](int x, int y) {
        const std::size_t pos = cursor[y * v.tiles_x + x]++;
        sc.lists[pos] = static_cast<std::uint32_t>(k);
        if (sc.want_slots) sc.slot_of[pos] = slot++;
      });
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
