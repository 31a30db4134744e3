// The MLP kernels of mlp_kernels.h compiled for x86-64-v3 (AVX2, FMA), 8-float vectors.
#include <cstddef>
#include <cstring>

#include "mlp_kernels_table.h"

namespace sd::mlp_avx2 {
#include "mlp_kernels.h"
}  // namespace sd::mlp_avx2

namespace sd::mlp_impl {
namespace k = mlp_avx2::kernels_detail;
const KernelTable kAvx2{"avx2", k::rows_times, k::rows_dot, k::add_outer};
}  // namespace sd::mlp_impl
