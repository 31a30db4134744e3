// The MLP kernels of mlp_kernels.h compiled for the build's baseline instruction set.
#include <cstddef>
#include <cstring>

#include "mlp_kernels_table.h"

namespace sd::mlp_generic {
#include "mlp_kernels.h"
}  // namespace sd::mlp_generic

namespace sd::mlp_impl {
namespace k = mlp_generic::kernels_detail;
const KernelTable kBaseline{"baseline", k::rows_times, k::rows_dot, k::add_outer};
}  // namespace sd::mlp_impl
