// The batched projection (projection_core.inc), one register of Gaussians at a time. Included by
// raster_sse2.cpp, raster_avx2.cpp and raster_avx512.cpp with SD_PROJECT_NAME defined; the lane
// count follows from the target macros of that file.
#include <immintrin.h>
#include <sd/splat/fast_exp.h>

#include <cstring>

#include "raster_types.h"

namespace sd::detail {
namespace {
#include "projection_core.inc"

#if defined(__AVX512F__)
constexpr int kProjectLanes = 16;
#elif defined(__AVX__)
constexpr int kProjectLanes = 8;
#else
constexpr int kProjectLanes = 4;
#endif
typedef float pfloat __attribute__((vector_size(4 * kProjectLanes)));
typedef std::int32_t pint __attribute__((vector_size(4 * kProjectLanes)));
typedef float pfloat1 __attribute__((vector_size(4)));
typedef std::int32_t pint1 __attribute__((vector_size(4)));
}  // namespace

void SD_PROJECT_NAME(const ProjectionInput& in, std::size_t begin, std::size_t end, const View& v, Splat2D* out,
                     std::int32_t* rect, std::uint32_t* key, std::int32_t* tight, std::uint64_t* cover) {
  std::size_t i = begin;
  for (; i + kProjectLanes <= end; i += kProjectLanes)
    project_lanes<pfloat, pint>(in, i, v, out + i, rect + 4 * i, key + i, tight + 4 * i, cover + i);
  for (; i < end; ++i)
    project_lanes<pfloat1, pint1>(in, i, v, out + i, rect + 4 * i, key + i, tight + 4 * i, cover + i);
}

}  // namespace sd::detail
