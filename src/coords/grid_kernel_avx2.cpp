// The grid binding's interpolation kernel compiled for avx2 (flags set in src/CMakeLists.txt).
#define SD_GRID_KERNEL_NAME grid_points_avx2
#include "grid_kernel.inc"
