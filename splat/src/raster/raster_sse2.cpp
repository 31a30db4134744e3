// The tile kernel compiled for SSE2 (flags set in splat/CMakeLists.txt).
#define SD_KERNEL_NAME raster_tile_sse2
#define SD_BACKWARD_NAME backward_tile_sse2
#include "raster_kernel.inc"
#define SD_PROJECT_NAME project_sse2
#include "project_kernel.inc"
