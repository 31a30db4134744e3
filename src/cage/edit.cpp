#include <sd/core/cage/edit.h>
#include <sd/core/error.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace sd {

EditedCage edit_cage(const Mesh& cage, const std::vector<bool>& region, const CageEdit& e) {
  if (region.size() != static_cast<std::size_t>(cage.V.rows()))
    throw InvalidInput("edit_cage: region size does not match the cage");
  std::vector<Eigen::Index> sel;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i)
    if (region[static_cast<std::size_t>(i)]) sel.push_back(i), centroid += cage.V.row(i).transpose();
  if (sel.empty()) throw InvalidInput("the region selects no cage vertex");
  centroid /= static_cast<double>(sel.size());
  const Eigen::Vector3d c = e.center ? *e.center : centroid;
  const double angle = e.angle_deg * M_PI / 180.0;
  const bool rotates = e.op == EditOp::Rotate || e.op == EditOp::Bend || e.op == EditOp::Twist;
  if (rotates && !(e.axis.norm() > 0)) throw InvalidInput("the rotation axis is zero");
  const Eigen::Vector3d axis = rotates ? Eigen::Vector3d(e.axis.normalized()) : e.axis;
  // Bend and twist: the progression direction and its extent over the region.
  Eigen::Vector3d along = e.op == EditOp::Twist ? axis : e.along;
  double extent = 0;
  if (e.op == EditOp::Bend || e.op == EditOp::Twist) {
    if (!(along.norm() > 0)) throw InvalidInput("the bend direction is zero");
    along.normalize();
    for (Eigen::Index i : sel) extent = std::max(extent, (cage.V.row(i).transpose() - c).dot(along));
    if (!(extent > 0))
      throw InvalidInput("no selected vertex lies beyond the centre along the " +
                         std::string(e.op == EditOp::Bend ? "bend direction" : "twist axis") +
                         "; move the centre to where the bend should start");
  }
  Mesh out = cage;
  double max_move = 0;
  for (Eigen::Index i : sel) {
    const Eigen::Vector3d v = cage.V.row(i).transpose();
    Eigen::Vector3d w = v;
    switch (e.op) {
      case EditOp::Translate:
        w = v + e.by;
        break;
      case EditOp::Rotate:
        w = c + Eigen::AngleAxisd(angle, axis) * (v - c);
        break;
      case EditOp::Scale:
        w = c + e.factors.cwiseProduct(v - c);
        break;
      case EditOp::Bend:
      case EditOp::Twist: {
        const double t = std::clamp((v - c).dot(along) / extent, 0.0, 1.0);
        w = c + Eigen::AngleAxisd(angle * t, axis) * (v - c);
        break;
      }
    }
    out.V.row(i) = w.transpose();
    max_move = std::max(max_move, (w - v).norm());
  }
  return {std::move(out), {sel.size(), max_move, c}};
}

EditFrame parse_edit_frame(const std::string& name, const std::string& what) {
  if (name == "file" || name == "ply") return EditFrame::File;
  if (name == "playcanvas" || name == "supersplat") return EditFrame::PlayCanvas;
  throw InvalidInput(what + ": unknown frame '" + name + "' (file or playcanvas)");
}

Eigen::Matrix3d frame_to_file(EditFrame frame) {
  return frame == EditFrame::PlayCanvas ? Eigen::Vector3d(-1, -1, 1).asDiagonal().toDenseMatrix()
                                        : Eigen::Matrix3d::Identity();
}

CageEdit edit_to_file(const CageEdit& e, EditFrame frame) {
  const Eigen::Matrix3d F = frame_to_file(frame);
  CageEdit out = e;
  out.by = F * e.by;
  out.axis = F * e.axis;
  out.along = F * e.along;
  if (e.center) out.center = F * *e.center;
  return out;
}

Region region_to_file(const Region& r, EditFrame frame) {
  const Eigen::Matrix3d F = frame_to_file(frame);
  Region out = r;
  out.center = F * r.center;
  out.lo = F * r.lo;  // a box's corners may come in any order
  out.hi = F * r.hi;
  out.normal = F * r.normal;  // n·v = (F n)·(F v): the same offset
  return out;
}

std::pair<Eigen::Vector3d, double> euler_to_axis_angle(const Eigen::Vector3d& deg) {
  const Eigen::Vector3d rad = deg * (M_PI / 180.0);
  const Eigen::Matrix3d R =
      (Eigen::AngleAxisd(rad.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rad.y(), Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(rad.x(), Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::AngleAxisd aa(R);
  if (aa.angle() == 0.0) return {Eigen::Vector3d::UnitZ(), 0.0};
  return {aa.axis(), aa.angle() * 180.0 / M_PI};
}

}  // namespace sd
