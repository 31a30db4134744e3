// The batched transport kernel compiled for sse2 (flags set in splat/CMakeLists.txt).
#define SD_TRANSPORT_NAME transport_lanes_sse2
#include "transport_kernel.inc"
