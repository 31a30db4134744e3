// The batched transport kernel compiled for avx2 (flags set in splat/CMakeLists.txt).
#define SD_TRANSPORT_NAME transport_lanes_avx2
#include "transport_kernel.inc"
