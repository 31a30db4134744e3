// The MLP kernels of mlp_kernels.h compiled for the build's baseline instruction set.
#include <algorithm>
#include <cstddef>
#include <cstring>

namespace sd::mlp_generic {
#include "mlp_kernels.h"
}  // namespace sd::mlp_generic

namespace sd::mlp_impl {
void rows_times_generic(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t q, float* out) {
  mlp_generic::kernels_detail::rows_times(in, n, p, M, q, out);
}
void add_outer_generic(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G) {
  mlp_generic::kernels_detail::add_outer(d, n, m, a, k, G);
}
}  // namespace sd::mlp_impl
