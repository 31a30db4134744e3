// The batched transport kernel compiled for avx512 (flags set in splat/CMakeLists.txt).
#define SD_TRANSPORT_NAME transport_lanes_avx512
#include "transport_kernel.inc"
