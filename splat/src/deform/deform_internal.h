#pragma once
// What CageDeformer and the sampled deformation share: the transport loop over a range of
// Gaussians, outside/drop bookkeeping, and the binding's basis displacement and key. Private to
// sd::splat.
#include <sd/core/coords/binding.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/deform.h>
#include <sd/splat/gaussians.h>

#include <functional>
#include <vector>

namespace sd::detail {

inline Eigen::MatrixX3d centres(const Gaussians& g, std::size_t first, std::size_t count) {
  return g.means.middleRows(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(count)).cast<double>();
}

// transport_gaussians over Gaussians [first, first + count) of `g`, adding their figures to
// `st`; with Outside::Drop the Gaussians to remove get keep[i] = 0 (removed by count_and_drop once
// every range is done). Progress reports (first + done, total).
void transport_range(Gaussians& g, std::size_t first, std::size_t count, std::size_t total,
                     const std::function<CentreMap()>& map_for_task, const TransportOptions& o, std::vector<char>& keep,
                     DeformStats& st);
// With `from` (a scene of g's shape; its opacities and extras are the caller's to copy), the
// Gaussians are read from it and written to g, those kept outside copied.
void transport_range(Gaussians& g, std::size_t first, std::size_t count, std::size_t total,
                     const std::function<BatchCentreMap()>& map_for_task, const TransportOptions& o,
                     std::vector<char>& keep, DeformStats& st, const Gaussians* from = nullptr);
// A per-Gaussian map as a batch map (called for each Gaussian of the batch in turn).
std::function<BatchCentreMap()> one_at_a_time(const std::function<CentreMap()>& map_for_task);

// Removes the Gaussians whose keep flag is 0 and counts them.
void count_and_drop(Gaussians& g, const std::vector<char>& keep, DeformStats& st);

// Fingerprint of a scene's centres (ties a saved binding to its scene).
std::uint64_t gaussians_fingerprint(const Gaussians& g);
// A quicker one for the same check in memory (every deform of a bound deformer): 8 bytes at a
// time, blocks in parallel; not stored in any file.
std::uint64_t centres_check(const Gaussians& g);

// What a saved binding of `g` to `cage` with `coords` must match.
BindingKey binding_key(const Gaussians& g, const Mesh& cage, Coords coords);

// The binding's basis displacement for `target` (target − rest): vertex moves, then for Green
// coordinates s_j n'_j − n_j per face (stretch factor times deformed normal, minus rest normal).
Eigen::MatrixX3d basis_displacement(const Mesh& cage, const Mesh& target, Coords coords);

}  // namespace sd::detail
