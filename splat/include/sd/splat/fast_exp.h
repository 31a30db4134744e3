#pragma once
/// \file exp(x) for float, written once for scalars and GCC vector types so the tiled SIMD
/// rasterizer and the scalar reference renderer compute bit-identical values.
///
/// Cody–Waite range reduction x = n·ln2 + r with |r| ≤ ln2/2, then the degree-7 minimax
/// polynomial of Cephes' expf, then scaling by 2^n through the exponent bits. Maximum relative
/// error against libm's expf is a few ulp (tested) on the range the rasterizer uses (x ≤ 0);
/// defined for x ≤ 88 (larger x overflows the exponent bits).
/// Inputs below −80 are clamped to −80 (result 1.8e-35, far under the 1/255 alpha cut-off): the
/// result and its product with any opacity ≥ 1/255 stay normal floats, because denormal
/// arithmetic costs a microcode assist per lane on x86 and the far lanes of every splat hit it.
#include <cstdint>
#include <cstring>

namespace sd {

namespace detail {
inline float round_magic(float t) {
  // Adding and subtracting 1.5·2^23 rounds to nearest integer for |t| < 2^22.
  // (IEEE semantics: without -ffast-math the compiler may not fold the pair away.)
  const float m = 12582912.0f;
  return (t + m) - m;
}
inline float pow2_int(float n) {
  const std::int32_t bits = (static_cast<std::int32_t>(n) + 127) << 23;
  float r;
  std::memcpy(&r, &bits, sizeof r);
  return r;
}
}  // namespace detail

inline constexpr float kExpLo = -80.0f;

/// exp(x) for scalar float (same operations as the vector version).
inline float fast_exp(float x) {
  x = x < kExpLo ? kExpLo : x;
  const float n = detail::round_magic(x * 1.44269504088896341f);
  float r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  const float r2 = r * r;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r2 + r;
  p = p + 1.0f;
  return p * detail::pow2_int(n);
}

#if defined(__GNUC__)
/// Float/int vectors of the width the target's registers hold (AVX-512: 16, AVX: 8, SSE2: 4).
#if defined(__AVX512F__)
inline constexpr int kLanes = 16;
#elif defined(__AVX__)
inline constexpr int kLanes = 8;
#else
inline constexpr int kLanes = 4;
#endif
typedef float vfloat __attribute__((vector_size(4 * kLanes)));
typedef std::int32_t vint __attribute__((vector_size(4 * kLanes)));

/// exp(x) lane-wise, the same operation sequence as `fast_exp(float)`.
__attribute__((always_inline)) inline vfloat fast_exp(vfloat x) {
  const vfloat lo = vfloat{} + kExpLo;
  x = x < lo ? lo : x;
  const vfloat magic = vfloat{} + 12582912.0f;
  const vfloat n = (x * 1.44269504088896341f + magic) - magic;
  vfloat r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  const vfloat r2 = r * r;
  vfloat p = vfloat{} + 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r2 + r;
  p = p + 1.0f;
  const vint bits = (__builtin_convertvector(n, vint) + 127) << 23;
  vfloat scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}
#endif

}  // namespace sd
