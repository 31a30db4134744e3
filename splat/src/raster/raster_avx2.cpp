// The tile kernel compiled for AVX2 (flags set in splat/CMakeLists.txt).
#define SD_KERNEL_NAME raster_tile_avx2
#define SD_BACKWARD_NAME backward_tile_avx2
#include "raster_kernel.inc"
#define SD_PROJECT_NAME project_avx2
#include "project_kernel.inc"
