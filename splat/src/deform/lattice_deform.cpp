// Deformation of a Gaussian scene by a control lattice (free-form deformation; lattice.h).
#include <sd/core/error.h>
#include <sd/splat/deform.h>

#include <algorithm>
#include <chrono>
#include <cmath>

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
    throw InvalidInput("the lattice has " + std::to_string(L.nodes()) + " nodes, the deformed nodes " +
                       std::to_string(nodes.rows()));
  if (!nodes.allFinite()) throw InvalidInput("the deformed lattice nodes are not all finite");
  if (nodes == L.rest_nodes()) {  // the identity: nothing moves, to the bit
    DeformStats st;
    st.gaussians = static_cast<std::size_t>(g.size());
    for (Eigen::Index i = 0; i < g.size(); ++i) st.inside += L.contains(g.means.row(i).transpose().cast<double>());
    st.outside_kept = st.gaussians - st.inside;
    st.det_min = st.det_max = st.inside ? 1.0 : 0.0;
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return st;
  }
  const CentreMap map = [&](Eigen::Index, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& J) {
    if (!L.contains(x)) return false;
    lattice_map(L, nodes, basis, x, y, J);
    return true;
  };
  TransportOptions o;
  o.grain = 4096;
  o.progress = progress;
  DeformStats st = transport_gaussians(
      g, [&] { return map; }, o);
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace sd
