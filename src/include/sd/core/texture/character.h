#pragma once
/// \file A generated character with the artefact cases of cage-based texture transfer ([cage-filtering]
/// §3, [ncz-transfer]): a textured source cage with holes and a target head with internal parts.
/// For tests, benchmarks and `texturetransfer --make-example`.
///
/// The cage is a latitude–longitude unit sphere (u = longitude / 2π, v = 1 − colatitude / π,
/// the seam split in UV) with two holes: the mouth (16° around the mouth direction) and one on
/// the back of the head (12°). The target (mouth direction −z turned 17° down, so +z faces the
/// viewer) holds:
///  - the head: a finer sphere of radius 0.96 with a mouth opening of 20° (wider than the cage's
///    hole, so a ring of what lies behind it sees the cage's rim);
///  - the skull (radius 0.55), two eyes (radius 0.11) behind closed lids, the mouth bag (an open
///    cup behind the opening, a separate component as in many character meshes), teeth (a curved
///    slab behind the mouth spanning ±19°) and a tongue (deeper, lower): internal geometry;
///  - an accessory: a separate slab on the side of the head, outside it and inside the cage.
#include <sd/core/image/image.h>
#include <sd/core/texture/textured_mesh.h>

#include <cstdint>
#include <vector>

namespace sd {

enum class CharacterPart : std::uint8_t { Head, Skull, Eye, Teeth, Tongue, Accessory, MouthBag };
const char* character_part_name(CharacterPart p);

struct NczCharacterOptions {
  int cage_rings = 24;  ///< the cage's latitude bands (twice as many longitude steps)
  int head_rings = 40;  ///< the target head's latitude bands
  int part_steps = 8;   ///< grid steps across each internal part and the accessory
};

struct NczCharacter {
  TexturedMesh cage;
  Mesh target;
  std::vector<CharacterPart> vertex_part;       ///< per target vertex
  std::vector<int> face_part;                   ///< per target face: the part as a segment label
  Eigen::Vector3d mouth, back_hole, accessory;  ///< unit directions of the mouth, the cage's back hole, the accessory
  double mouth_cage_degrees = 18, mouth_head_degrees = 20, back_hole_degrees = 12;
  double accessory_degrees = 10;  ///< half-width of the accessory's square patch
};

/// Builds the character. Throws InvalidInput for resolutions below 6 (rings) or 2 (steps).
NczCharacter make_ncz_character(const NczCharacterOptions& options = {});

/// A texture for the cage: a latitude–longitude chart of coloured squares with a darker grid
/// (`size` × `size`/2 pixels), so a wrong UV shows as a wrong colour.
Image character_texture(int size);

}  // namespace sd
