#pragma once
// The MLP kernels of one instruction set (mlp_kernels.h, compiled once per set).
#include <cstddef>

namespace sd::mlp_impl {

struct KernelTable {
  const char* name;
  void (*rows_times)(const float* in, std::size_t n, std::size_t p, const float* M, std::size_t ldm, std::size_t q,
                     float* out);
  void (*rows_dot)(const float* in, std::size_t n, std::size_t p, const float* Wt, std::size_t q, float* out);
  void (*add_outer)(const float* d, std::size_t n, std::size_t m, const float* a, std::size_t k, float* G);
};

extern const KernelTable kBaseline;  // the build's instruction set
extern const KernelTable kAvx2;      // x86-64-v3: AVX2 and FMA
extern const KernelTable kAvx512;    // x86-64-v4: AVX-512 F/BW/CD/DQ/VL

}  // namespace sd::mlp_impl
