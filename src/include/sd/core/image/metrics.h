#pragma once
/// \file Image quality metrics as [metrics] defines them, on RGB in [0, 1] (the first three
/// channels; sizes must match, else InvalidInput).
///  - PSNR = −10·log10(MSE) over the three channels (200 dB for identical images).
///  - SSIM (Wang et al. 2004): 11×11 Gaussian window, σ = 1.5, K1 = 0.01, K2 = 0.03, L = 1, per
///    channel over the windows that lie wholly inside the image ("valid"), averaged over windows
///    and channels. Images smaller than the window are refused.
#include <sd/core/image/image.h>

namespace sd {

/// PSNR in dB of `a` against `b` (same size; infinite for identical images), and mean SSIM.
double psnr(const Image& a, const Image& b);
double ssim(const Image& a, const Image& b);

}  // namespace sd
