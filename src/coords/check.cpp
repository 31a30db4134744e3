#include <sd/core/cage/verify.h>
#include <sd/core/coords/check.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>

namespace sd {

void check_cage(const Mesh& cage, const std::string& what) {
  if (cage.F.rows() == 0) throw InvalidInput(what + ": no faces");
  if (!cage.V.allFinite()) throw InvalidInput(what + ": non-finite vertex coordinates");
  const MeshReport r = check_mesh(cage);
  if (!r.is_closed_outward_manifold())
    throw InvalidInput(what + ": a cage must be a closed, manifold, outward-oriented triangle mesh (" + r.summary() +
                       ")");
  // Overlapping parts or a fold through itself make inside and outside (and the coordinates)
  // meaningless: 161 of 500 interior points came out "outside" of two overlapping boxes.
  if (const auto p = first_self_intersection(cage))
    throw InvalidInput(what + ": the cage intersects itself (faces " + std::to_string(p->first) + " and " +
                       std::to_string(p->second) + "): a cage must be a simple closed surface");
}

void check_cage_target(const Mesh& rest, const Mesh& target, const std::string& rest_name,
                       const std::string& target_name) {
  if (target.V.rows() != rest.V.rows())
    throw InvalidInput(target_name + " has " + std::to_string(target.V.rows()) + " vertices, " + rest_name + " has " +
                       std::to_string(rest.V.rows()));
  if (target.F.rows() != rest.F.rows() || target.F != rest.F)
    throw InvalidInput(target_name + " does not have the faces of " + rest_name + " (" +
                       std::to_string(target.F.rows()) + " vs " + std::to_string(rest.F.rows()) +
                       " faces, or a different order): export it keeping the vertex order");
  if (!target.V.allFinite()) throw InvalidInput(target_name + ": non-finite vertex coordinates");
}

}  // namespace sd
