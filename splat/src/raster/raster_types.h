#pragma once
// Internal to sd::splat: plain data shared by the projection, the renderers and the per-ISA tile
// kernels. Deliberately free of Eigen and of any inline function: the kernels are compiled with
// AVX2/AVX-512 flags, and an inline function they emitted out of line could be picked by the
// linker for the baseline code too.
#include <cstddef>
#include <cstdint>

namespace sd::detail {

constexpr int kTile = 16;

// Projected Gaussian, in depth-sorted order for the raster loop.
struct alignas(64) Splat2D {  // one cache line
  float mx, my;               // pixel-space centre (pixel centres at integers)
  float ca, cb, cc;           // conic (inverse 2D covariance): power = −½(ca dx² + cc dy²) − cb dx dy
  float opacity;
  float r, g, b;
  float z;
  float ex, ey;  // half-extents of the region where o·exp(power) ≥ 1/255 (+1 px margin)
  float tau;     // ln(255·o): that region is ½ dᵀ conic d ≤ tau
};

struct View {
  float R[9], t[3];
  float fx, fy, cx, cy;  // cx, cy already shifted so pixel centres are integers
  float tan_fovx_pos, tan_fovx_neg, tan_fovy_pos, tan_fovy_neg;
  float campos[3];
  int W, H, tiles_x, tiles_y;
};

struct TileOut {
  float* rgb;
  float* alpha;
  float* depth;
  std::uint32_t* contrib;
  const float* background;  // 3 floats
};

struct TileCounters {
  std::uint64_t blended = 0, evaluated = 0;
};

// What the projection reads of a scene (row-major arrays of Gaussians) and of the options.
struct ProjectionInput {
  const float* means;           // N×3
  const float* rotations;       // N×4, (w, x, y, z), not necessarily normalized
  const float* log_scales;      // N×3
  const float* opacity_logits;  // N
  float near_plane;
  bool antialiased;
};

// The geometric projection of Gaussians [begin, end) (projection_core.inc), one register of
// Gaussians at a time; out, rect and key are indexed by Gaussian.
// Besides the reference's rectangles: `tight`, the rectangles narrowed to the 1/255 regions, and
// `cover`, a bit per tile of them reached where they span one row, one column or 2×2 tiles
// (larger ones are left to the caller; see projection_core.inc).
using ProjectFn = void (*)(const ProjectionInput& in, std::size_t begin, std::size_t end, const View& v, Splat2D* out,
                           std::int32_t* rect, std::uint32_t* key, std::int32_t* tight, std::uint64_t* cover);
void project_sse2(const ProjectionInput&, std::size_t, std::size_t, const View&, Splat2D*, std::int32_t*,
                  std::uint32_t*, std::int32_t*, std::uint64_t*);
void project_avx2(const ProjectionInput&, std::size_t, std::size_t, const View&, Splat2D*, std::int32_t*,
                  std::uint32_t*, std::int32_t*, std::uint64_t*);
void project_avx512(const ProjectionInput&, std::size_t, std::size_t, const View&, Splat2D*, std::int32_t*,
                    std::uint32_t*, std::int32_t*, std::uint64_t*);

using RasterTileFn = void (*)(int tx, int ty, const View& v, const Splat2D* splats, const std::uint32_t* list,
                              std::size_t count, const TileOut& out, TileCounters& counters);

void raster_tile_sse2(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t, const TileOut&,
                      TileCounters&);

// The silhouette's backward pass over one tile (raster_kernel.inc): dl_dalpha and alpha are whole
// W·H images (alpha may be null); entry n of the tile's list adds its 6 partials to
// eg[6·slots[n] ..].
using BackwardTileFn = void (*)(int tx, int ty, const View& v, const Splat2D* splats, const std::uint32_t* list,
                                std::size_t count, const std::uint32_t* slots, const float* dl_dalpha, double* eg,
                                float* alpha);
void backward_tile_sse2(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t, const std::uint32_t*,
                        const float*, double*, float*);
void backward_tile_avx2(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t, const std::uint32_t*,
                        const float*, double*, float*);
void backward_tile_avx512(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t,
                          const std::uint32_t*, const float*, double*, float*);
void raster_tile_avx2(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t, const TileOut&,
                      TileCounters&);
void raster_tile_avx512(int, int, const View&, const Splat2D*, const std::uint32_t*, std::size_t, const TileOut&,
                        TileCounters&);

}  // namespace sd::detail
