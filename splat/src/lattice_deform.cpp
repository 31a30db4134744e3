// Deformation of a Gaussian scene by a control lattice (free-form deformation; lattice.h).
#include <sd/core/error.h>
#include <sd/splat/deform.h>
#include <sd/splat/transport.h>

#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>

namespace sd {

Lattice robust_lattice(const Gaussians& g, const Eigen::Vector3i& n, double margin) {
  if (g.size() == 0) throw InvalidInput("a lattice over an empty scene");
  Lattice L;
  L.n = n;
  std::vector<float> col(static_cast<std::size_t>(g.size()));
  for (int a = 0; a < 3; ++a) {
    for (Eigen::Index i = 0; i < g.size(); ++i) col[static_cast<std::size_t>(i)] = g.means(i, a);
    auto q = [&](double p) {
      const std::size_t k = static_cast<std::size_t>(p * static_cast<double>(col.size() - 1));
      std::nth_element(col.begin(), col.begin() + static_cast<std::ptrdiff_t>(k), col.end());
      return static_cast<double>(col[k]);
    };
    const double lo = q(0.01), hi = q(0.99);
    const double pad = std::max(margin * (hi - lo), 1e-6 * std::max(1.0, std::abs(lo) + std::abs(hi)));
    L.lo(a) = lo - pad, L.hi(a) = hi + pad;
  }
  return L;
}

DeformStats deform_gaussians_lattice(Gaussians& g, const Lattice& L, const Eigen::MatrixX3d& nodes, LatticeBasis basis,
                                     const std::function<void(std::size_t, std::size_t)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  check_lattice(L, "lattice");
  if (nodes.rows() != L.nodes())
    throw InvalidInput("the lattice has " + std::to_string(L.nodes()) + " nodes, the deformed nodes " + std::to_string(nodes.rows()));
  if (!nodes.allFinite()) throw InvalidInput("the deformed lattice nodes are not all finite");
  DeformStats st;
  st.gaussians = static_cast<std::size_t>(g.size());
  std::vector<char> inside(static_cast<std::size_t>(g.size()));
  for (Eigen::Index i = 0; i < g.size(); ++i) inside[static_cast<std::size_t>(i)] = L.contains(g.means.row(i).transpose().cast<double>());
  st.inside = static_cast<std::size_t>(std::count(inside.begin(), inside.end(), 1));
  st.outside_kept = st.gaussians - st.inside;
  if (nodes == L.rest_nodes()) {  // the identity: nothing moves, to the bit
    st.det_min = st.det_max = st.inside ? 1.0 : 0.0;
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return st;
  }
  std::mutex m;
  std::size_t done = 0;
  double det_min = INFINITY, det_max = -INFINITY, disp_max = 0, disp_sum = 0;
  std::size_t inverted = 0, moved = 0;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, g.size(), 4096), [&](const tbb::blocked_range<Eigen::Index>& r) {
    double lo = INFINITY, hi = -INFINITY, dmax = 0, dsum = 0;
    std::size_t inv = 0, mv = 0;
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      if (!inside[static_cast<std::size_t>(i)]) continue;
      const Eigen::Vector3d x = g.means.row(i).transpose().cast<double>();
      Eigen::Vector3d y;
      Eigen::Matrix3d J;
      lattice_map(L, nodes, basis, x, y, J);
      const double det = J.determinant();
      lo = std::min(lo, det), hi = std::max(hi, det);
      if (!transport_gaussian(g, i, y, J)) ++inv;
      const double d = (y - x).norm();
      dmax = std::max(dmax, d), dsum += d;
      ++mv;
    }
    const std::lock_guard<std::mutex> lock(m);
    det_min = std::min(det_min, lo), det_max = std::max(det_max, hi);
    disp_max = std::max(disp_max, dmax), disp_sum += dsum;
    inverted += inv, moved += mv;
    done += static_cast<std::size_t>(r.size());
    if (progress) progress(done, st.gaussians);
  });
  st.moved = moved, st.inverted = inverted;
  st.det_min = moved ? det_min : 0.0, st.det_max = moved ? det_max : 0.0;
  st.displacement_max = disp_max, st.displacement_mean = moved ? disp_sum / static_cast<double>(moved) : 0.0;
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace sd
