// The MLP kernels of mlp_kernels.h compiled for x86-64-v4 (AVX-512), 16-float vectors.
#include <cstddef>
#include <cstring>

#include "mlp_kernels_table.h"

#define SD_MLP_VECTOR_FLOATS 16
namespace sd::mlp_avx512 {
#include "mlp_kernels.h"
}  // namespace sd::mlp_avx512

namespace sd::mlp_impl {
namespace k = mlp_avx512::kernels_detail;
const KernelTable kAvx512{"avx512", k::rows_times, k::rows_dot, k::add_outer};
}  // namespace sd::mlp_impl
