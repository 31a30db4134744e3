#pragma once
/// \file Real spherical harmonics up to degree 3 with the constants and sign conventions of the
/// reference 3DGS rasterizer (graphdeco-inria `forward.cu`, [3dgs-raster]).
#include <array>

namespace sd {

inline constexpr float kShC0 = 0.28209479177387814f;
inline constexpr float kShC1 = 0.4886025119029199f;
inline constexpr float kShC2[5] = {1.0925484305920792f, -1.0925484305920792f, 0.31539156525252005f,
                                   -1.0925484305920792f, 0.5462742152960396f};
inline constexpr float kShC3[7] = {-0.5900435899266435f, 2.890611442640554f, -0.4570457994644658f, 0.3731763325901154f,
                                   -0.4570457994644658f, 1.445305721320277f, -0.5900435899266435f};

/// Evaluates the SH colour of one Gaussian for unit view direction (x, y, z) (from the camera
/// centre towards the Gaussian), in the reference's operation order:
/// result = Σ basis·coeff + 0.5, clamped below at 0 (no upper clamp).
/// `coeffs` holds 3·(degree+1)² floats, coefficient-major (coeffs[3k + c]); only the first
/// (degree+1)² coefficients are read.
inline std::array<float, 3> eval_sh_color(int degree, const float* coeffs, float x, float y, float z) {
  std::array<float, 3> out;
  for (int c = 0; c < 3; ++c) {
    const float* s = coeffs + c;  // s[3k] is coefficient k of this channel
    float r = kShC0 * s[0];
    if (degree > 0) {
      r = r - kShC1 * y * s[3] + kShC1 * z * s[6] - kShC1 * x * s[9];
      if (degree > 1) {
        const float xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
        r = r + kShC2[0] * xy * s[12] + kShC2[1] * yz * s[15] + kShC2[2] * (2.0f * zz - xx - yy) * s[18] +
            kShC2[3] * xz * s[21] + kShC2[4] * (xx - yy) * s[24];
        if (degree > 2) {
          r = r + kShC3[0] * y * (3.0f * xx - yy) * s[27] + kShC3[1] * xy * z * s[30] +
              kShC3[2] * y * (4.0f * zz - xx - yy) * s[33] +
              kShC3[3] * z * (2.0f * zz - 3.0f * xx - 3.0f * yy) * s[36] +
              kShC3[4] * x * (4.0f * zz - xx - yy) * s[39] + kShC3[5] * z * (xx - yy) * s[42] +
              kShC3[6] * x * (xx - 3.0f * yy) * s[45];
        }
      }
    }
    r += 0.5f;
    out[c] = r < 0.0f ? 0.0f : r;
  }
  return out;
}

}  // namespace sd
