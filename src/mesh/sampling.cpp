#include <sd/core/error.h>
#include <sd/core/mesh/sampling.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <vector>

namespace sd {

SurfaceSamples sample_surface(const Mesh& mesh, std::size_t n, std::uint64_t seed) {
  const Eigen::Index F = mesh.F.rows();
  if (F == 0) throw InvalidInput("sample_surface: mesh has no faces");
  std::vector<double> cdf(static_cast<std::size_t>(F));
  double acc = 0;
  for (Eigen::Index f = 0; f < F; ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    acc += 0.5 * (b - a).cross(c - a).norm();
    cdf[f] = acc;
  }
  if (!(acc > 0)) throw InvalidInput("sample_surface: mesh has zero area");
  Rng rng(seed);
  SurfaceSamples s;
  s.points.resize(static_cast<Eigen::Index>(n), 3);
  s.normals.resize(static_cast<Eigen::Index>(n), 3);
  s.faces.resize(static_cast<Eigen::Index>(n));
  for (std::size_t k = 0; k < n; ++k) {
    const double u = rng.uniform() * acc;
    const Eigen::Index f = std::min<Eigen::Index>(F - 1, std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
    double r1 = rng.uniform(), r2 = rng.uniform();
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    s.points.row(static_cast<Eigen::Index>(k)) = (a + r1 * (b - a) + r2 * (c - a)).transpose();
    Eigen::Vector3d nrm = (b - a).cross(c - a);
    const double len = nrm.norm();
    s.normals.row(static_cast<Eigen::Index>(k)) =
        (len > 0 ? Eigen::Vector3d(nrm / len) : Eigen::Vector3d::UnitZ()).transpose();
    s.faces(static_cast<Eigen::Index>(k)) = static_cast<int>(f);
  }
  return s;
}

}  // namespace sd
