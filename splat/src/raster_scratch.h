#pragma once
// Internal to sd::splat: the rasterizer's scratch buffers and its first two phases (preprocess,
// depth sort and per-tile lists), shared by the forward pass (rasterizer.cpp) and the
// silhouette's backward pass (silhouette.cpp) so that both see the same tiles and order.
#include <sd/splat/rasterizer.h>
#include <tbb/task_arena.h>

#include <optional>
#include <vector>

#include "raster_types.h"

namespace sd {


struct Rasterizer::Scratch {
  std::vector<detail::Splat2D> splat, sorted;  // per Gaussian; the visible ones in depth order
  std::vector<std::int32_t> rect, tight, sorted_rect;  // the reference's tile rectangles; narrowed (TileCover)
  std::vector<std::uint64_t> cover, sorted_cover;     // per narrowed rectangle of ≤ 64 tiles: a bit per tile reached
  std::vector<std::uint32_t> key, keys, order, k2, v2, counts, lists;  // order: sorted → Gaussian index
  std::vector<std::size_t> chunk_visible, offsets;                     // offsets: per (tile, chunk) into lists
  std::size_t bchunks = 1;                                             // chunks of the sorted list per tile
  std::vector<detail::TileCounters> counters;
  std::optional<tbb::task_arena> arena;
  int arena_threads = 0;
};

namespace detail {
/// Phases 1 and 2 of a render: fills sc.sorted, sc.order, sc.lists, sc.offsets and the stats'
/// visible, tile entries and timings. Tile t's list is lists[offsets[t·bchunks] .. offsets[(t+1)·bchunks]).
void prepare_tiles(const Gaussians& g, const View& v, const RasterOptions& o, Rasterizer::Scratch& sc,
                   RenderStats& stats);
}  // namespace detail

}  // namespace sd
