#pragma once
/// \file Metro-like surface distances ([metrics]) between two meshes.
#include <sd/core/mesh/mesh.h>

#include <cstddef>
#include <cstdint>

namespace sd {

/// Metro-like distances between two surfaces A and B.
struct SurfaceDistances {
  /// One direction each: from samples of A to the surface of B, and back. Absolute units.
  double max_ab = 0, mean_ab = 0, rms_ab = 0;
  double max_ba = 0, mean_ba = 0, rms_ba = 0;
  double diagonal = 1;  ///< bounding-box diagonal of A (the reference for relative figures)
  double hausdorff() const { return max_ab > max_ba ? max_ab : max_ba; }
  /// Symmetric mean and RMS: the larger of the two directions (as Metro reports the worse side).
  double mean() const { return mean_ab > mean_ba ? mean_ab : mean_ba; }
  double rms() const { return rms_ab > rms_ba ? rms_ab : rms_ba; }
};

/// Distances by dense sampling: `samples` area-uniform points on each mesh plus all its vertices,
/// each measured to the other surface (closest point through an Embree BVH). Deterministic.
SurfaceDistances surface_distances(const Mesh& a, const Mesh& b, std::size_t samples = 100000, std::uint64_t seed = 1);

/// Enclosed volume (signed; positive for outward closed meshes).
double mesh_volume(const Mesh& m);

}  // namespace sd
