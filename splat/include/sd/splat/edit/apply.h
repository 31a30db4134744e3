#pragma once
/// \file An edit file's maps (edit_file.h) and their application to a splat scene: each edit is a
/// forward map of space, a nested-cage map or a lattice map, applied in the file's order; the
/// Gaussians move through transport_gaussians (deform.h): centres by the chain's map, covariances
/// by J Σ Jᵀ and SH rotated, J the product of the edits' Jacobians. Gaussians nothing moves stay
/// untouched, to the bit.
#include <sd/core/coords/lattice.h>
#include <sd/core/coords/nested.h>
#include <sd/splat/deform.h>
#include <sd/splat/edit/edit_file.h>
#include <sd/splat/gaussians.h>

#include <cstddef>
#include <functional>
#include <variant>
#include <vector>

namespace sd {

/// A lattice edit as a map: rest lattice → moved nodes.
struct LatticeStep {
  Lattice lattice;
  LatticeBasis basis = LatticeBasis::Trilinear;
  Eigen::MatrixX3d nodes;
  bool identity = false;  ///< the nodes are the rest nodes: nothing moves
  /// f(x) and its Jacobian; x outside the box is kept (J = I).
  Eigen::Vector3d forward(const Eigen::Vector3d& x, Eigen::Matrix3d* J) const;
};

/// One edit of a splat scene: a nested-cage map or a lattice map.
using EditStep = std::variant<NestedCageMap, LatticeStep>;

/// Every edit of the file at animation time t (1: the file's edit), cages and lattices, in order.
/// Throws InvalidInput naming the file, the edit and the time when an intermediate cage fails the
/// checks.
std::vector<EditStep> edit_chain(const EditFile& edit, double t = 1);

/// The nested-cage maps of every edit at animation time t. Throws InvalidInput as edit_chain, and
/// for a lattice edit (only splat scenes take those: edit_chain; a field needs the map's inverse).
std::vector<NestedCageMap> edit_maps(const EditFile& edit, double t = 1);

/// Applies a chain of edits to every Gaussian of `g` (see the file comment). The figures count a
/// Gaussian as inside when the chain moves it (the others are kept, in outside_kept); det J and
/// the displacements are over the moved ones. `progress(done, total)` is called now and then.
DeformStats edit_gaussians(Gaussians& g, const std::vector<EditStep>& steps,
                           const std::function<void(std::size_t, std::size_t)>& progress = {});
DeformStats edit_gaussians(Gaussians& g, const std::vector<NestedCageMap>& maps,
                           const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace sd
