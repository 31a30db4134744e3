#pragma once
/// \file Forward rendering of Gaussian scenes: the reference 3DGS tile rasterizer on the CPU.
///
/// Implements [3dgs-raster] (graphdeco-inria diff-gaussian-rasterization, forward pass):
/// EWA projection with the 1.3·tan(fov/2) clamp, +0.3 dilation, 3σ radius, 16×16 tiles,
/// per-tile lists in depth order (ties by Gaussian index, as the reference's stable radix sort),
/// α = min(0.99, o·exp(power)), α < 1/255 skipped, a pixel stops at T < 1e-4 without adding that
/// Gaussian, SH degree 0..3, background C + T·bg.
///
/// `render` is the fast path (threads over tiles, 16-lane rows); `render_reference` is a plain
/// per-pixel loop over all Gaussians with the same math, used by the tests to check it.
/// Both evaluate exp with `sd::fast_exp` so they agree bit for bit in practice.
#include <sd/core/image/image.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace sd {

/// Instruction set of the blending kernel. All give bit-identical images; Auto picks the widest
/// the CPU supports (AVX-512, else AVX2, else SSE2).
enum class SimdLevel { Auto, Sse2, Avx2, Avx512 };

/// Whether this CPU can run the kernel for `level`.
bool simd_supported(SimdLevel level);

/// Background, SH degree, near plane, antialiasing and threads of a render.
struct RasterOptions {
  std::array<float, 3> background{0.0f, 0.0f, 0.0f};
  int sh_degree = 3;                 ///< cap: min(scene degree, this) bands are used
  bool antialiased = false;          ///< mip-splatting opacity compensation ([3dgs-raster], step 3)
  float near_plane = 0.2f;           ///< Gaussians with view-space z ≤ this are culled
  int threads = 0;                   ///< 0: all hardware threads
  SimdLevel simd = SimdLevel::Auto;  ///< kernel choice (for tests and benchmarks)
};

/// Counts of a render: visible Gaussians, tile entries, blended fragments, covered pixels.
struct RenderStats {
  std::size_t visible = 0;       ///< Gaussians listed in at least one tile (render(): whose 1/255 region reaches one)
  std::size_t tile_entries = 0;  ///< (Gaussian, tile) pairs listed
  std::uint64_t blended = 0;     ///< Gaussian–pixel blends (sum of `contributors`)
  std::uint64_t evaluated = 0;   ///< Gaussian–pixel pairs whose α was computed (fast path)
  std::uint64_t covered_pixels = 0;  ///< pixels with alpha > 1/255
  double preprocess_ms = 0, sort_ms = 0, raster_ms = 0;
};

/// Per-pixel outputs, row-major, top row first.
struct RenderResult {
  int width = 0, height = 0;
  std::vector<float> rgb;                   ///< W·H·3, C + T·background
  std::vector<float> alpha;                 ///< W·H, 1 − T
  std::vector<float> depth;                 ///< W·H, expected view depth Σ zαT / (1 − T); 0 where nothing blended
  std::vector<std::uint32_t> contributors;  ///< W·H, Gaussians blended into the pixel
  RenderStats stats;

  Image rgb_image() const;
  /// RGB, alpha, depth as a 5-channel image (for EXR output with channels R,G,B,A,Z).
  Image rgbaz_image() const;
};

/// Renders `g` seen by `cam`. Throws InvalidInput for an invalid camera.
RenderResult render(const Gaussians& g, const Camera& cam, const RasterOptions& options = {});

/// The same renderer holding its scratch buffers (and thread arena) between frames: rendering
/// many views through one `Rasterizer` into one `RenderResult` avoids re-allocating (and
/// page-faulting) tens of MB per frame. Not thread-safe; use one per thread.
class Rasterizer {
 public:
  Rasterizer();
  ~Rasterizer();
  Rasterizer(const Rasterizer&) = delete;
  Rasterizer& operator=(const Rasterizer&) = delete;
  /// Renders into `out`, reusing its storage. Throws InvalidInput for an invalid camera.
  void render(const Gaussians& g, const Camera& cam, const RasterOptions& options, RenderResult& out);

  struct Scratch;  ///< opaque scratch storage (defined in rasterizer.cpp)

 private:
  std::unique_ptr<Scratch> scratch_;
};

/// The scalar reference: for every pixel, loops over all Gaussians in (depth, index) order
/// and blends those whose tile rectangle covers the pixel's tile. O(pixels × Gaussians): for tests.
RenderResult render_reference(const Gaussians& g, const Camera& cam, const RasterOptions& options = {});

}  // namespace sd
