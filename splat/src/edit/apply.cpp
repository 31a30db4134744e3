// An edit file's maps applied to splats (apply.h): the chain of nested-cage and lattice maps per
// Gaussian, through the one transport loop (transport_gaussians).
#include <sd/core/error.h>
#include <sd/splat/edit/apply.h>

#include <cstdio>
#include <functional>
#include <variant>

namespace sd {

namespace {

Eigen::Vector3d step_forward(const NestedCageMap& m, const Eigen::Vector3d& x, Eigen::Matrix3d* J) {
  return m.forward(x, J);
}
Eigen::Vector3d step_forward(const EditStep& s, const Eigen::Vector3d& x, Eigen::Matrix3d* J) {
  return std::visit([&](const auto& m) { return m.forward(x, J); }, s);
}

// Centres by the chain's map, J Σ Jᵀ and SH by the product of its Jacobians; a Gaussian the
// chain leaves where it is with J = I is outside every edit and untouched.
template <class Step>
DeformStats edit_through(Gaussians& g, const std::vector<Step>& maps,
                         const std::function<void(std::size_t, std::size_t)>& progress) {
  const CentreMap map = [&](Eigen::Index, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& J) {
    y = x;
    J.setIdentity();
    for (const Step& m : maps) {
      Eigen::Matrix3d Jk;
      y = step_forward(m, y, &Jk);
      J = Jk * J;
    }
    return !(y == x && J == Eigen::Matrix3d::Identity());
  };
  TransportOptions o;
  o.grain = 256;
  o.progress = progress;
  return transport_gaussians(
      g, [&] { return map; }, o);
}

// The nested-cage map of entry e at time t, its errors naming the file and the time.
NestedCageMap nested_map(const EditFile& spec, const EditEntry& e, double t) {
  try {
    return NestedCageMap(e.inner, target_at(e, t), e.outer, e.options);
  } catch (const InvalidInput& x) {
    char at[48];
    std::snprintf(at, sizeof at, " (at animation time %.3f)", t);
    throw InvalidInput(spec.file.string() + ": " + x.what() + at);
  }
}

}  // namespace

DeformStats edit_gaussians(Gaussians& g, const std::vector<NestedCageMap>& maps,
                           const std::function<void(std::size_t, std::size_t)>& progress) {
  return edit_through(g, maps, progress);
}
DeformStats edit_gaussians(Gaussians& g, const std::vector<EditStep>& steps,
                           const std::function<void(std::size_t, std::size_t)>& progress) {
  return edit_through(g, steps, progress);
}

Eigen::Vector3d LatticeStep::forward(const Eigen::Vector3d& x, Eigen::Matrix3d* J) const {
  if (identity || !lattice.contains(x)) {
    if (J) J->setIdentity();
    return x;
  }
  Eigen::Vector3d y;
  Eigen::Matrix3d Jl;
  lattice_map(lattice, nodes, basis, x, y, Jl);
  if (J) *J = Jl;
  return y;
}

std::vector<EditStep> edit_chain(const EditFile& spec, double t) {
  std::vector<EditStep> steps;
  for (const EditEntry& e : spec.edits) {
    if (e.lattice) {
      LatticeStep l;
      l.lattice = *e.lattice, l.basis = e.lattice_basis, l.nodes = target_at(e, t);
      l.identity = l.nodes == e.inner.V;
      steps.emplace_back(std::move(l));
      continue;
    }
    steps.emplace_back(nested_map(spec, e, t));
  }
  return steps;
}

std::vector<NestedCageMap> edit_maps(const EditFile& spec, double t) {
  std::vector<NestedCageMap> maps;
  for (const EditEntry& e : spec.edits) {
    if (e.lattice)
      throw InvalidInput(spec.file.string() + ": " + e.where +
                         ": a lattice edit moves a splat scene (splatdeform --edit); radiance fields and cage fitting "
                         "take nested-cage edits");
    maps.push_back(nested_map(spec, e, t));
  }
  return maps;
}

}  // namespace sd
