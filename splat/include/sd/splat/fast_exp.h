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
/// Round to nearest for |t| < 2^22 by the 1.5·2^23 trick (matches the SIMD kernels).
inline float round_magic(float t) {
  // Adding and subtracting 1.5·2^23 rounds to nearest integer for |t| < 2^22.
  // (IEEE semantics: without -ffast-math the compiler may not fold the pair away.)
  const float m = 12582912.0f;
  return (t + m) - m;
}
/// 2^n for an integer-valued float n in the normal range, by building the exponent bits.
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

/// exp(x) lane-wise for a GCC vector type VF (float lanes) with matching int vector VI: the
/// same operation sequence as `fast_exp(float)`, so every lane equals the scalar result.
template <class VF, class VI>
__attribute__((always_inline)) inline VF fast_exp_v(VF x) {
  const VF lo = VF{} + kExpLo;
  x = x < lo ? lo : x;
  const VF magic = VF{} + 12582912.0f;
  const VF n = (x * 1.44269504088896341f + magic) - magic;
  VF r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  const VF r2 = r * r;
  VF p = VF{} + 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r2 + r;
  p = p + 1.0f;
  const VI bits = (__builtin_convertvector(n, VI) + 127) << 23;
  VF scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

/// ln(x) lane-wise for positive normal x (GCC vector types VF/VI, one lane for scalars): x =
/// m·2^e with m in [√½, √2), then Cephes' logf polynomial in m − 1. Within a few ulp of libm's
/// logf (tested); used where only a bound is needed (the rasterizer's 1/255 regions), so that
/// every instruction set computes the same floats. Zero, negative, denormal and non-finite
/// inputs give unspecified values.
template <class VF, class VI>
__attribute__((always_inline)) inline VF fast_log_v(VF x) {
  VI bits;
  std::memcpy(&bits, &x, sizeof bits);
  VI e = ((bits >> 23) & 0xFF) - 126;
  bits = (bits & 0x007FFFFF) | 0x3F000000;  // m in [0.5, 1)
  VF m;
  std::memcpy(&m, &bits, sizeof m);
  const VI small = m < 0.707106781186547524f;
  e = small ? e - 1 : e;
  m = small ? m + m - 1.0f : m - 1.0f;
  const VF z = m * m;
  VF y = VF{} + 7.0376836292e-2f;
  y = y * m + -1.1514610310e-1f;
  y = y * m + 1.1676998740e-1f;
  y = y * m + -1.2420140846e-1f;
  y = y * m + 1.4249322787e-1f;
  y = y * m + -1.6668057665e-1f;
  y = y * m + 2.0000714765e-1f;
  y = y * m + -2.4999993993e-1f;
  y = y * m + 3.3333331174e-1f;
  y = y * m * z;
  const VF fe = __builtin_convertvector(e, VF);
  y = y + fe * -2.12194440e-4f;
  y = y + -0.5f * z;
  return (m + y) + fe * 0.693359375f;
}

/// ln(x) for scalar float (the one-lane fast_log_v).
inline float fast_log(float x) {
  typedef float f1 __attribute__((vector_size(4)));
  typedef std::int32_t i1 __attribute__((vector_size(4)));
  f1 v{x};
  return fast_log_v<f1, i1>(v)[0];
}

}  // namespace sd
