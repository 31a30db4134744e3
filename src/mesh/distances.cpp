#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/mesh/sampling.h>
#include <sd/core/mesh/spatial.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>

namespace sd {

namespace {
struct OneWay {
  double max = 0, sum = 0, sum2 = 0;
  std::size_t n = 0;
};

OneWay one_way(const Mesh& from, const MeshIndex& to, std::size_t samples, std::uint64_t seed) {
  const SurfaceSamples s = sample_surface(from, samples, seed);
  Eigen::MatrixX3d pts(s.points.rows() + from.V.rows(), 3);
  pts << s.points, from.V;
  return tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, pts.rows(), 1024), OneWay{},
      [&](const tbb::blocked_range<Eigen::Index>& r, OneWay acc) {
        for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
          const double d = to.closest_point(pts.row(i).transpose()).distance;
          acc.max = std::max(acc.max, d);
          acc.sum += d;
          acc.sum2 += d * d;
          ++acc.n;
        }
        return acc;
      },
      [](OneWay a, const OneWay& b) {
        a.max = std::max(a.max, b.max);
        a.sum += b.sum;
        a.sum2 += b.sum2;
        a.n += b.n;
        return a;
      });
}
}  // namespace

SurfaceDistances surface_distances(const Mesh& a, const Mesh& b, std::size_t samples, std::uint64_t seed) {
  if (a.F.rows() == 0 || b.F.rows() == 0) throw InvalidInput("surface_distances: both meshes need faces");
  const MeshIndex ia(a), ib(b);
  const OneWay ab = one_way(a, ib, samples, seed), ba = one_way(b, ia, samples, seed + 1);
  SurfaceDistances d;
  d.max_ab = ab.max;
  d.mean_ab = ab.sum / ab.n;
  d.rms_ab = std::sqrt(ab.sum2 / ab.n);
  d.max_ba = ba.max;
  d.mean_ba = ba.sum / ba.n;
  d.rms_ba = std::sqrt(ba.sum2 / ba.n);
  Eigen::Vector3d lo, hi;
  bounding_box(a, lo, hi);
  d.diagonal = (hi - lo).norm();
  return d;
}

double mesh_volume(const Mesh& m) { return check_mesh(m).signed_volume; }

}  // namespace sd
