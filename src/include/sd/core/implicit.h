#pragma once
/// \file Meshing implicit functions and sampling surfaces.
#include <sd/core/mesh.h>

#include <cstdint>
#include <functional>

namespace sd {

/// Scalar field f(p): negative inside, positive outside.
using ScalarField = std::function<double(const Eigen::Vector3d&)>;

/// Zero level set of `f` over the box [lo, hi] sampled on a grid of spacing `step`, by marching
/// tetrahedra (each cube split into 6 tetrahedra around its main diagonal, the same split in every
/// cube, so faces match between neighbours). If f > 0 on the whole box boundary the result is a
/// closed, 2-manifold, outward-oriented triangle mesh; vertices are shared between faces.
/// `f` should be a signed distance or close to one: grid values within 0.05·step of zero are moved
/// to ±0.05·step, which keeps every output vertex at least about 5 % of a step away from grid
/// vertices (no sliver triangles, no coincident vertices) at the price of moving the surface by
/// at most that much there.
/// `f` is evaluated from several threads at once and must be thread-safe.
/// Throws InvalidInput for an empty box, a non-positive step or more than 2^31 grid points.
Mesh mesh_implicit(const ScalarField& f, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double step);

struct SurfaceSamples {
  Eigen::MatrixX3d points;   ///< N×3
  Eigen::MatrixX3d normals;  ///< N×3 unit face normals
  Eigen::VectorXi faces;     ///< N face indices
};

/// N points uniformly distributed by area over the triangles of `mesh`, deterministic for a seed.
SurfaceSamples sample_surface(const Mesh& mesh, std::size_t n, std::uint64_t seed);

/// Small deterministic random number generator (SplitMix64), identical on every platform.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Standard normal (Box–Muller).
  double normal();

 private:
  std::uint64_t s_;
};

}  // namespace sd
