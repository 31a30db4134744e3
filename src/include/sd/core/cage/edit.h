#pragma once
/// \file Scripted cage edits (`cageedit`), for users without Blender and for reproducible demos:
/// move the selected vertices of a cage by a translation, rotation, scale, bend or twist. Vertex
/// order and faces are kept, so the result is a valid `--target` for its cage.
///
///  - translate: v' = v + by
///  - rotate:    v' = c + R(axis, angle) (v − c)
///  - scale:     v' = c + diag(factors) (v − c)
///  - bend:      v' = c + R(axis, angle · t) (v − c), t = clamp((v − c)·along / L, 0, 1), L the
///               largest (v − c)·along over the region: the rotation grows from nothing at the
///               pivot plane to `angle` at the far end, so a straight limb curves.
///  - twist:     the same with along = axis: a progressive rotation about the axis.
/// The centre c defaults to the centroid of the selected vertices.
#include <sd/core/cage/region.h>
#include <sd/core/mesh/mesh.h>

#include <optional>
#include <string>
#include <vector>

namespace sd {

/// The edit operations (see the file comment for their formulas).
enum class EditOp { Translate, Rotate, Scale, Bend, Twist };

/// One edit: the operation and its parameters (unused ones are ignored).
struct CageEdit {
  EditOp op = EditOp::Translate;
  Eigen::Vector3d by = Eigen::Vector3d::Zero();       ///< translate
  Eigen::Vector3d factors = Eigen::Vector3d::Ones();  ///< scale
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();    ///< rotate, bend, twist
  Eigen::Vector3d along = Eigen::Vector3d::UnitY();   ///< bend
  double angle_deg = 0;
  std::optional<Eigen::Vector3d> center;
};

/// What an edit moved: selected vertices, the largest move, the centre used.
struct CageEditStats {
  std::size_t selected = 0;
  double max_move = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
};

/// Applies `edit` to the vertices where `region` is true. Throws InvalidInput for an empty
/// region, a zero axis, or a bend/twist whose region does not extend beyond the centre.
/// The edited cage and what the edit moved.
struct EditedCage {
  Mesh cage;
  CageEditStats stats;
};
EditedCage edit_cage(const Mesh& cage, const std::vector<bool>& region, const CageEdit& edit);

/// "translate", "rotate", "scale", "bend", "twist". Throws InvalidInput naming `flag`.
EditOp parse_edit_op(const std::string& name, const std::string& flag = "--op");

/// The frame an edit's numbers are typed in. `File`: the scene file's own coordinates.
/// `PlayCanvas`: SuperSplat's and splat-transform's, which show a PLY scene turned by π about z —
/// their (x, y, z) is the file's (−x, −y, z) — so a translation (a, b, c) typed there moves the
/// file's points by (−a, −b, c) and an Euler rotation (x, y, z) there is Rz(z)·Ry(−y)·Rx(−x) here.
enum class EditFrame { File, PlayCanvas };
/// "file" (or "ply") / "playcanvas" (or "supersplat"); InvalidInput naming `what` otherwise.
EditFrame parse_edit_frame(const std::string& name, const std::string& what);
/// The rotation from the frame's coordinates to the file's (identity for File).
Eigen::Matrix3d frame_to_file(EditFrame frame);
/// The same edit in file coordinates: `by`, `axis`, `along` and the centre turned (scale factors
/// are per axis and the turn maps each axis onto itself, so they stay).
CageEdit edit_to_file(const CageEdit& edit, EditFrame frame);
/// The same region in file coordinates (index lists unchanged).
Region region_to_file(const Region& region, EditFrame frame);
/// The rotation Rz(z)·Ry(y)·Rx(x) of Euler angles in degrees (PlayCanvas's order: SuperSplat's
/// rotation fields, splat-transform's -r) as the axis and angle (degrees) of a rotate edit.
std::pair<Eigen::Vector3d, double> euler_to_axis_angle(const Eigen::Vector3d& degrees);

}  // namespace sd
