#pragma once
/// \file The Gaussian scene: struct-of-arrays storage of a 3DGS scene, as trained (pre-activation).
///
/// Shapes (N Gaussians, K = (sh_degree+1)² SH coefficients per channel):
///  - `means`          N×3  world positions
///  - `rotations`      N×4  quaternion (w, x, y, z), unnormalized as stored; normalize before use
///  - `log_scales`     N×3  log of the standard deviations along the rotated axes
///  - `opacity_logits` N    opacity = sigmoid(logit)
///  - `sh`             N×(3K) SH coefficients, coefficient-major: `sh(i, 3*k + c)` is coefficient k
///                     of channel c (k = 0 is the DC term, INRIA's f_dc). Colour = 0.5 + SH(dir).
/// Σ = R S Sᵀ Rᵀ with S = diag(exp(log_scales)), R from the normalized quaternion ([3dgs-ply]).
#include <sd/core/ply.h>
#include <sd/splat/sh.h>  // kShC0: base colour = 0.5 + kShC0 · f_dc

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace sd {

/// A per-Gaussian property the toolkit does not interpret (normals, training statistics, labels).
/// Values are held as double, which represents every PLY scalar type exactly, and written back
/// in their original type so a read→write round trip is bit-exact.
struct ExtraProperty {
  std::string name;
  PlyType type = PlyType::Float32;
  std::vector<double> values;  ///< one per Gaussian
};

/// A 3DGS scene as stored (pre-activation), struct of arrays; shapes in the file comment.
struct Gaussians {
  using RowsX3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using RowsX4f = Eigen::Matrix<float, Eigen::Dynamic, 4, Eigen::RowMajor>;
  using RowsXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  RowsX3f means;
  RowsX4f rotations;
  RowsX3f log_scales;
  Eigen::VectorXf opacity_logits;
  RowsXf sh;
  int sh_degree = 0;

  std::vector<ExtraProperty> extras;                        ///< unknown properties, in file order
  std::vector<std::string> comments;                        ///< PLY header comments (text after "comment ")
  PlyFormat source_format = PlyFormat::BinaryLittleEndian;  ///< format of the file read

  /// Number of Gaussians.
  Eigen::Index size() const { return means.rows(); }
  /// SH coefficients per channel for the current degree: (deg+1)².
  int sh_coeffs() const { return (sh_degree + 1) * (sh_degree + 1); }
  /// Allocates every array for `n` Gaussians of SH degree `degree` (0..3), zero-filled,
  /// rotations set to identity. Extras are cleared.
  void resize(Eigen::Index n, int degree);
  /// Like resize but leaves the values uninitialized (for readers that fill every entry).
  /// Large arrays are backed by huge pages where the OS allows (fewer page faults).
  void allocate(Eigen::Index n, int degree);
  /// Keeps the Gaussians whose `keep[i]` is true (extras included), preserving order.
  void filter(const std::vector<bool>& keep);
};

/// Opacity from a logit, and back.
inline float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }
inline float logit(float p) { return std::log(p / (1.0f - p)); }

/// 3×3 covariance Σ = R S Sᵀ Rᵀ of Gaussian i in float, as the reference computes it.
Eigen::Matrix3f covariance(const Gaussians& g, Eigen::Index i);

}  // namespace sd
