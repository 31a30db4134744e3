#pragma once
/// \file Volume rendering along one ray (Max 1995; NeRF): samples i at distances t_i with
/// lengths δ_i, density σ_i ≥ 0 and colour c_i:
///     α_i = 1 − exp(−σ_i δ_i),  T_i = Π_{j<i} (1 − α_j),  w_i = T_i α_i,
///     C = Σ w_i c_i + T_end · background,  opacity = 1 − T_end,  depth = Σ w_i t_i / (1 − T_end)
/// (expected depth of what was hit; 0 when nothing was). Marching stops once T drops below
/// `min_transmittance` (the remaining samples are treated as not there, as Instant-NGP does).
/// The backward pass gives ∂L/∂σ_i = δ_i (T_{i+1} c_i·g − S_i·g) with S_i = Σ_{k>i} w_k c_k +
/// T_end·background, and ∂L/∂c_i = w_i g, for g = ∂L/∂C (plus the opacity term).
#include <array>
#include <cstddef>

namespace sd {

/// One ray's composited colour, opacity (1 − T) and expected depth.
struct Composite {
  std::array<float, 3> rgb{0, 0, 0};
  float opacity = 0;
  float depth = 0;
  int used = 0;  ///< samples composited before early termination
};

/// Composites n samples (rgb: n×3). `background` is added under the remaining transmittance.
Composite composite(const float* sigma, const float* rgb, const float* t, const float* dt, int n,
                    const std::array<float, 3>& background, float min_transmittance = 1e-4f);

/// Gradients of L with respect to σ_i and c_i (d_sigma: n, d_rgb: n×3; entries past `used` are
/// set to zero) given ∂L/∂C (`d_color`) and ∂L/∂opacity (`d_opacity`), for the composite `c`
/// that composite() returned with the same inputs.
void composite_backward(const float* sigma, const float* rgb, const float* dt, int n,
                        const std::array<float, 3>& background, const Composite& c, const std::array<float, 3>& d_color,
                        float d_opacity, float* d_sigma, float* d_rgb);

/// Clips the ray o + t·d to the box [lo, hi]: returns false when it misses, else the entry and
/// exit distances (t_near ≥ 0).
bool clip_ray_box(const float o[3], const float d[3], const float lo[3], const float hi[3], float& t_near,
                  float& t_far);

}  // namespace sd
