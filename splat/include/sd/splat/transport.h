#pragma once
/// \file Moving one Gaussian by a local affine map x ↦ μ' + J (x − μ) (the cage map's value and
/// Jacobian at the Gaussian, [gaussian-transport]): mean μ', covariance Σ' = J Σ Jᵀ with rotation and
/// scales re-extracted from the SVD of J·R·S (det U = +1), and the view-dependent SH bands 1–3
/// rotated by the rotation part of J (polar decomposition) so highlights stay attached.
/// Opacity and the DC term are unchanged.
#include <sd/core/coords/rotation.h>  // polar_rotation
#include <sd/splat/gaussians.h>
#include <sd/splat/rasterizer.h>  // SimdLevel

#include <Eigen/Core>

namespace sd {

/// The real SH basis of degree ≤ 3 in the reference rasterizer's conventions (signs included),
/// in double: out[k] for k < (degree+1)², colour = 0.5 + Σ_k coeff_k · out[k].
void sh_basis(int degree, const Eigen::Vector3d& dir, double out[16]);

/// Per-band matrices that rotate SH coefficients: with c' = rotate(c), the new colour in
/// direction d equals the old colour in direction Rᵀd (appearance turns with the geometry).
struct ShRotation {
  Eigen::Matrix3d band1;
  Eigen::Matrix<double, 5, 5> band2;
  Eigen::Matrix<double, 7, 7> band3;
};
/// Bands above `degree` are left as identities (not computed); band 1 is exact in closed form
/// (P R Pᵀ, P the basis' axis permutation), bands 2–3 are solved from 7 sample directions.
ShRotation sh_rotation(const Eigen::Matrix3d& R, int degree = 3);
/// The condition number of the band-3 matrix sh_rotation solves (its fixed sample directions).
double sh_rotation_condition();

/// Rotates the coefficients of one Gaussian (`coeffs`: 3·(degree+1)² floats, coefficient-major).
void rotate_sh(float* coeffs, int degree, const ShRotation& rotation);

/// Moves Gaussian i: mean ← mu, covariance ← J Σ Jᵀ, SH bands rotated by polar_rotation(J).
/// Returns false when det J ≤ 0 (an inverted or collapsed neighbourhood; it is still moved).
bool transport_gaussian(Gaussians& g, Eigen::Index i, const Eigen::Vector3d& mu, const Eigen::Matrix3d& J);

/// The same for Gaussians idx[0, n) with maps (mu[k], J[k]), sixteen at a time in vector registers
/// (the kernel of the widest instruction set this CPU has, every variant giving the same bits):
/// what the transport loop calls. transport_gaussian is this for one Gaussian. `level` picks the
/// kernel (tests; InvalidInput where the CPU lacks it).
void transport_batch(Gaussians& g, const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* mu,
                     const Eigen::Matrix3d* J, SimdLevel level = SimdLevel::Auto);
/// The same with the Gaussians read from `from` (rotations, scales, SH; of g's shape) and written to
/// g: a rest scene moved into a scene kept between calls without copying it first.
void transport_batch(const Gaussians& from, Gaussians& g, const Eigen::Index* idx, std::size_t n,
                     const Eigen::Vector3d* mu, const Eigen::Matrix3d* J, SimdLevel level = SimdLevel::Auto);

}  // namespace sd
