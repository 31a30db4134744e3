#pragma once
// Internal to sd::splat: the rasterizer's scratch buffers and its first two phases (preprocess,
// depth sort and per-tile lists), shared by the forward pass (rasterizer.cpp) and the
// silhouette's backward pass (silhouette.cpp) so that both see the same tiles and order.
#include <sd/splat/rasterizer.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <vector>

#include "raster_types.h"

namespace sd {

struct Rasterizer::Scratch {
  std::vector<detail::Splat2D> splat, sorted;          // per Gaussian; the visible ones in depth order
  std::vector<std::int32_t> rect, tight, sorted_rect;  // the reference's tile rectangles; narrowed (TileCover)
  std::vector<std::uint64_t> cover, sorted_cover;      // per narrowed rectangle of ≤ 64 tiles: a bit per tile reached
  std::vector<std::uint32_t> key, keys, order, k2, v2, counts, lists;  // order: sorted → Gaussian index
  std::vector<std::size_t> chunk_visible, offsets;                     // offsets: per (tile, chunk) into lists
  std::size_t bchunks = 1;                                             // chunks of the sorted list per tile
  std::vector<detail::TileCounters> counters;
  // With `want_slots` (the silhouette's backward pass): the entries regrouped Gaussian by Gaussian,
  // in list order — kstart[k] .. kstart[k+1] for the k-th nearest, slot_of[x] the slot of entry x.
  bool want_slots = false;
  std::vector<std::uint32_t> kstart, slot_of;
  std::optional<tbb::task_arena> arena;
  int arena_threads = 0;
};

namespace detail {
// Which tiles of a Gaussian's rectangle its 1/255 region reaches. Entries of the reference's
// rectangle (3σ) that blend nothing in a tile are left out of that tile's list, which changes no
// pixel: the rectangle is often far larger than the region of a faint or thin Gaussian (at 1M
// Gaussians, 1080p: 3.07M entries become 2.32M). The projection (projection_core.inc) narrows the
// rectangle to the region's bounding box (half-extents ex, ey, with their pixel of margin) and
// decides boxes of one row, one column or 2×2 tiles; for larger boxes this tests the ellipse per
// tile: the minimum of dᵀ conic d over the tile's rectangle of pixel centres against 2·tau (tau
// carries the projection's margin; a further 0.1 % and 1e-4 absorb this test's own rounding).
struct TileCover {
  const Splat2D& s;
  bool test = false;
  float kx = 0, ky = 0, lim = 0;
  TileCover(const Splat2D& sp, const std::int32_t* rc) : s(sp) {  // rc: the narrowed rectangle
    test = rc[2] - rc[0] >= 2 && rc[3] - rc[1] >= 2;
    if (test) {
      kx = -s.cb / s.cc;
      ky = -s.cb / s.ca;
      lim = 2.0f * s.tau * 1.001f + 1e-4f;
    }
  }
  bool touches(int tx, int ty, const View& v) const {
    if (!test) return true;
    const float x0 = static_cast<float>(tx * kTile) - s.mx, y0 = static_cast<float>(ty * kTile) - s.my;
    const float x1 = static_cast<float>(std::min(v.W, (tx + 1) * kTile) - 1) - s.mx;
    const float y1 = static_cast<float>(std::min(v.H, (ty + 1) * kTile) - 1) - s.my;
    if (x0 <= 0.0f && x1 >= 0.0f && y0 <= 0.0f && y1 >= 0.0f) return true;
    auto q = [&](float dx, float dy) { return s.ca * dx * dx + 2.0f * s.cb * dx * dy + s.cc * dy * dy; };
    auto on_x = [&](float dx) { return q(dx, std::clamp(kx * dx, y0, y1)); };  // an edge x = const
    auto on_y = [&](float dy) { return q(std::clamp(ky * dy, x0, x1), dy); };  // an edge y = const
    return std::min(std::min(on_x(x0), on_x(x1)), std::min(on_y(y0), on_y(y1))) <= lim;
  }
};

/// Calls f(tx, ty) for each tile whose list holds the k-th nearest visible Gaussian, in tile
/// order (the order of its entries in sc.lists).
template <class F>
void for_each_listed_tile(const Rasterizer::Scratch& sc, const View& v, std::size_t k, F&& f) {
  const std::int32_t* rc = &sc.sorted_rect[4 * k];
  const int w = rc[2] - rc[0];
  const std::uint64_t m = sc.sorted_cover[k];
  if (w * (rc[3] - rc[1]) <= 64) {
    for (int y = rc[1]; y < rc[3]; ++y)
      for (int x = rc[0]; x < rc[2]; ++x)
        if (m >> ((y - rc[1]) * w + (x - rc[0])) & 1) f(x, y);
  } else {
    const TileCover tc(sc.sorted[k], rc);
    for (int y = rc[1]; y < rc[3]; ++y)
      for (int x = rc[0]; x < rc[2]; ++x)
        if (tc.touches(x, y, v)) f(x, y);
  }
}

/// Phases 1 and 2 of a render: fills sc.sorted, sc.order, sc.lists, sc.offsets and the stats'
/// visible, tile entries and timings. Tile t's list is lists[offsets[t·bchunks] .. offsets[(t+1)·bchunks]).
void prepare_tiles(const Gaussians& g, const View& v, const RasterOptions& o, Rasterizer::Scratch& sc,
                   RenderStats& stats);
/// The silhouette backward tile kernel for the SIMD level (Auto: the widest this CPU has).
BackwardTileFn select_backward_kernel(SimdLevel level);
}  // namespace detail

}  // namespace sd
