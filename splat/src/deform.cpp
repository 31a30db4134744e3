#include <sd/core/cage_coords.h>
#include <sd/core/error.h>
#include <sd/core/winding.h>
#include <sd/splat/deform.h>
#include <sd/splat/transport.h>

#include <Eigen/Geometry>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <vector>

namespace sd {

void check_cage_pair(const Mesh& cage, const Mesh& target, const std::string& cage_name, const std::string& target_name) {
  check_cage(cage, cage_name);
  if (target.V.rows() != cage.V.rows())
    throw InvalidInput(target_name + " has " + std::to_string(target.V.rows()) + " vertices, " + cage_name + " has " +
                       std::to_string(cage.V.rows()));
  if (target.F.rows() != cage.F.rows() || target.F != cage.F)
    throw InvalidInput(target_name + " does not have the faces of " + cage_name + " (" + std::to_string(target.F.rows()) + " vs " +
                       std::to_string(cage.F.rows()) + " faces, or a different order): export it keeping the vertex order");
  if (!target.V.allFinite()) throw InvalidInput(target_name + ": non-finite vertex coordinates");
}

void deform_gaussians(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& o, DeformStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  check_cage_pair(cage, target);
  if (!(o.axis_step > 0)) throw InvalidInput("deform_gaussians: axis_step must be positive");
  const Eigen::Index n = g.size();
  const double scale = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
  std::vector<char> inside(static_cast<std::size_t>(n)), keep(static_cast<std::size_t>(n), 1);
  std::atomic<std::size_t> inverted{0};
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 32), [&](const tbb::blocked_range<Eigen::Index>& r) {
    Eigen::VectorXd w0, wp, wm;
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      const Eigen::Vector3d mu = g.means.row(i).cast<double>().transpose();
      inside[i] = winding_number(cage, mu) >= 0.5;
      if (!inside[i] && o.outside != Outside::Deform) {
        keep[i] = o.outside == Outside::Keep;
        continue;
      }
      Eigen::Quaterniond q(g.rotations(i, 0), g.rotations(i, 1), g.rotations(i, 2), g.rotations(i, 3));
      const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
      mean_value_coordinates(cage, mu, w0, scale);
      const Eigen::Vector3d mu2 = (w0.transpose() * target.V).transpose();
      // J·(R e_k) by central differences along axis k, offset axis_step·σ_k.
      Eigen::Matrix3d JR;
      for (int k = 0; k < 3; ++k) {
        const double h = o.axis_step * std::exp(static_cast<double>(g.log_scales(i, k)));
        const Eigen::Vector3d a = h * R.col(k);
        mean_value_coordinates(cage, mu + a, wp, scale);
        mean_value_coordinates(cage, mu - a, wm, scale);
        JR.col(k) = ((wp - wm).transpose() * target.V).transpose() / (2 * h);
      }
      const Eigen::Matrix3d J = JR * R.transpose();
      if (!transport_gaussian(g, i, mu2, J)) inverted.fetch_add(1, std::memory_order_relaxed);
    }
  });
  std::size_t in = 0, dropped = 0;
  for (Eigen::Index i = 0; i < n; ++i) in += inside[i], dropped += !keep[i];
  if (dropped) {
    std::vector<bool> k(keep.begin(), keep.end());
    g.filter(k);
  }
  if (stats) {
    stats->gaussians = static_cast<std::size_t>(n);
    stats->inside = in;
    stats->outside_kept = o.outside == Outside::Keep ? static_cast<std::size_t>(n) - in : 0;
    stats->outside_deformed = o.outside == Outside::Deform ? static_cast<std::size_t>(n) - in : 0;
    stats->dropped = dropped;
    stats->inverted = inverted.load();
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
}

}  // namespace sd
