// The MLP kernels of mlp_kernels.h compiled for x86-64-v3 (AVX2, FMA).
#include <algorithm>
#include <cstddef>
#include <cstring>

namespace sd::mlp_avx2 {
#include "mlp_kernels.h"
}  // namespace sd::mlp_avx2

namespace sd::mlp_impl {
void rows_times_avx2(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t q, float* out) {
  mlp_avx2::kernels_detail::rows_times(in, n, p, M, q, out);
}
void add_outer_avx2(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G) {
  mlp_avx2::kernels_detail::add_outer(d, n, m, a, k, G);
}
}  // namespace sd::mlp_impl
