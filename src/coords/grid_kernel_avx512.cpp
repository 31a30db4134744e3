// The grid binding's interpolation kernel compiled for avx512 (flags set in src/CMakeLists.txt).
#define SD_GRID_KERNEL_NAME grid_points_avx512
#include "grid_kernel.inc"
