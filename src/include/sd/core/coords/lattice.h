#pragma once
/// \file A regular control lattice as a deformation basis: free-form deformation (Sederberg &
/// Parry 1986) with trilinear or Bernstein weights — the "regular cage" of [cage-filtering] §4 (soft-robot
/// reconstruction: an undeformed proxy enclosed by a regular lattice whose node displacements move
/// the dense Gaussians).
///
/// Nodes P_ijk, i < nx, j < ny, k < nz, rest at lo + (i/(nx−1), j/(ny−1), k/(nz−1))·(hi − lo);
/// index i + nx·(j + ny·k). With s = (x − lo)/(hi − lo) ∈ [0, 1]³:
///  - trilinear: the cell of s, f(x) = Σ over its 8 corners of Π (1 − t) or t — C⁰ across cells,
///    exact inside each;
///  - Bernstein: f(x) = Σ_ijk B_i^{nx−1}(s_x) B_j^{ny−1}(s_y) B_k^{nz−1}(s_z) P_ijk — smooth,
///    every node moves every point.
/// Both reproduce any affine map of the nodes exactly (linear precision) and give the identity
/// for the rest nodes; the Jacobian is the exact derivative of f.
#include <Eigen/Core>

namespace sd {

enum class LatticeBasis { Trilinear, Bernstein };

struct Lattice {
  Eigen::Vector3i n = Eigen::Vector3i::Constant(2);  ///< nodes per axis, each ≥ 2
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Ones();

  Eigen::Index nodes() const { return static_cast<Eigen::Index>(n.x()) * n.y() * n.z(); }
  Eigen::Index index(int i, int j, int k) const {
    return i + static_cast<Eigen::Index>(n.x()) * (j + static_cast<Eigen::Index>(n.y()) * k);
  }
  /// The rest positions of the nodes (nodes() × 3).
  Eigen::MatrixX3d rest_nodes() const;
  /// True when x lies in the box (boundary included).
  bool contains(const Eigen::Vector3d& x) const {
    return (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all();
  }
};

/// Throws InvalidInput (naming `what`) unless every axis has 2..256 nodes and lo < hi.
void check_lattice(const Lattice& lattice, const char* what);

/// f(x) and its Jacobian for the deformed `nodes` (nodes() × 3); x inside the box.
void lattice_map(const Lattice& lattice, const Eigen::MatrixX3d& nodes, LatticeBasis basis, const Eigen::Vector3d& x,
                 Eigen::Vector3d& y, Eigen::Matrix3d& J);

}  // namespace sd
