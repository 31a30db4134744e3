// The tile kernel compiled for AVX512 (flags set in splat/CMakeLists.txt).
#define SD_KERNEL_NAME raster_tile_avx512
#define SD_BACKWARD_NAME backward_tile_avx512
#include "raster_kernel.inc"
#define SD_PROJECT_NAME project_avx512
#include "project_kernel.inc"
