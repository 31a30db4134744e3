#pragma once
/// \file Cage-based texture transfer with non-cosmetic-zone (NCZ) filtering ([ncz-transfer]:
/// Zhou et al., "Cage-based Texture Transfer with Geometric Filtering", 2026, as [cage-filtering] §3
/// describes it). A textured source cage gives its UVs to a target mesh's vertices, except where
/// the target's own geometry or the cage says the vertex is not cosmetic (internal parts, eyes,
/// teeth, tongue, regions behind holes):
///
///  1. For each target vertex p, the nearest cage triangle and its unit normal n.
///  2. The ray p + t·n. **Orientation** (the seed casts along n and implies the cage lies ahead):
///     a vertex inside the cage (behind the nearest triangle's plane, (p − q)·n < 0 for the closest
///     point q) casts along +n, the outward normal; a vertex outside it (a target that pokes
///     through its cage) casts along −n, back towards the cage. A vertex on the cage (closer than
///     `on_cage`) hits it at t = 0.
///  3. **Self test**: the ray hits the target itself *before the cage* (faces around p and hits
///     closer than a rounding distance excepted) → NCZ: the vertex lies on internal or occluded
///     geometry. Target hits beyond the cage (another part of the target outside it, the far side
///     of a concave shape) do not count, inside as outside; a vertex on the cage is hidden only by
///     a fold of the target within the `on_cage` band.
///  4. **Cage test**: otherwise a hit on the cage makes p valid, with the UV interpolated by the
///     hit's barycentric coordinates on the cage triangle; a hit on an artist-excluded cage face
///     makes it NCZ; a miss (a ray through a hole) makes it NCZ.
///  5. **Segment culling**: the target is split into segments (connected components, or a label
///     per face, the seed's way to express artist intent). For segment s, A_self(s) is the area of
///     its vertices that survive the self test and A_cage(s) of those that survive the cage test,
///     a vertex's area being a third of each of its faces in s. If A_cage / A_self < τ (0 when
///     A_self = 0) the whole segment is culled: every vertex of its faces becomes NCZ.
///
/// Default τ = 0.5: a segment is kept when at least half of what its own geometry leaves visible
/// also reaches the cage. The seed gives no value; 0.5 keeps a segment that a hole grazes (a
/// head's rim around the mouth) and culls one seen mostly through a hole (teeth, a tongue).
///
/// The naive baseline (`transfer_texture_naive`) gives every vertex the UV of its nearest cage
/// point: no filtering, what the seed's method is measured against.
#include <sd/core/mesh/mesh.h>
#include <sd/core/texture/textured_mesh.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace sd {

struct NczOptions {
  double threshold = 0.5;                 ///< τ: segments with A_cage / A_self below it are culled
  std::vector<int> face_segments;         ///< a segment label per target face; empty: connected components
  std::vector<char> excluded_cage_faces;  ///< per cage face (or empty): hits on these count as NCZ
  double on_cage = 1e-6;                  ///< relative to the target's bounding-box diagonal
  bool cull_segments = true;              ///< false: stop after the per-vertex tests
};

/// Why a vertex ended where it did.
enum class NczReason : std::uint8_t {
  Valid,          ///< reached the cage: has a transferred UV
  SelfHit,        ///< its ray hit the target first (internal or occluded)
  CageMiss,       ///< its ray missed the cage (a hole)
  Excluded,       ///< its ray hit an artist-excluded cage face
  SegmentCulled,  ///< valid on its own, but its segment was culled
  Unreferenced,   ///< on no face of the target (left out of everything)
};
const char* ncz_reason_name(NczReason r);

struct NczSegment {
  int label = 0;  ///< the face label, or the component index
  std::size_t faces = 0;
  double area_self = 0;  ///< A_self
  double area_cage = 0;  ///< A_cage
  double ratio = 0;      ///< A_cage / A_self (0 when A_self = 0)
  bool culled = false;
};

struct NczTimings {
  double index = 0;     ///< building the target's BVH and vertex–face lists (and the cage's, when not prepared)
  double nearest = 0;   ///< nearest cage triangles
  double rays = 0;      ///< self and cage tests
  double segments = 0;  ///< areas, ratios, culling
  double total = 0;
};

struct NczResult {
  std::vector<NczReason> reason;  ///< per target vertex
  Eigen::MatrixX2d uv;            ///< per target vertex; meaningful where reason is Valid
  std::vector<int> cage_face;     ///< the cage face the ray hit (−1 for none)
  std::vector<NczSegment> segments;
  NczTimings seconds;
  bool valid(Eigen::Index v) const { return reason[static_cast<std::size_t>(v)] == NczReason::Valid; }
  std::size_t count(NczReason r) const;
};

class MeshIndex;
namespace detail {
class NearGrid;
}

/// A source cage prepared once for any number of targets, as in the seed's interactive setting
/// where the cage is fixed and targets change: checked, its Embree BVH and normals built, and a
/// 64³ grid of nearest-face candidates over its bounding box (cells within four half-diagonals
/// of the cage list every face that can be nearest to a point of the cell, so queries there are
/// exact loops over a few faces; deeper cells ask the BVH). About 0.1–0.2 s for a 1k-face cage.
class NczCage {
 public:
  /// Throws InvalidInput for a cage without faces or without texture coordinates on every corner.
  /// The cage is referenced, not copied: it must outlive this object.
  explicit NczCage(const TexturedMesh& cage);
  ~NczCage();
  NczCage(const NczCage&) = delete;
  NczCage& operator=(const NczCage&) = delete;

  /// Runs the pipeline above on one thread. Throws InvalidInput for a target without faces or
  /// option sizes that do not match.
  NczResult transfer(const Mesh& target, const NczOptions& options = {}) const;
  /// The naive baseline: each target vertex takes the UV of the nearest point on the cage.
  Eigen::MatrixX2d naive(const Mesh& target) const;
  /// Seconds spent preparing the cage.
  double seconds() const { return seconds_; }

 private:
  const TexturedMesh& cage_;
  std::unique_ptr<MeshIndex> index_;
  std::unique_ptr<detail::NearGrid> near_;  // nearest-face candidates per grid cell
  Eigen::MatrixX3d normals_;
  double seconds_ = 0;
};

/// NczCage(cage).transfer(target, options); the result's index time includes the cage's.
NczResult transfer_texture_ncz(const TexturedMesh& cage, const Mesh& target, const NczOptions& options = {});

/// NczCage(cage).naive(target).
Eigen::MatrixX2d transfer_texture_naive(const TexturedMesh& cage, const Mesh& target);

/// What textured_target gave the target's faces.
struct TexturedTargetStats {
  std::size_t transferred = 0;       ///< faces whose three corners are valid
  std::size_t border = 0;            ///< faces with valid and NCZ corners (filled as textured_target says)
  std::size_t untextured = 0;        ///< faces left without UVs (no valid corner, and no own UV)
  std::size_t valid_without_uv = 0;  ///< valid vertices on no textured face (0 unless a border face lacks own UVs)
};

/// The target as a textured mesh: a corner at a vertex where `valid` is set takes that vertex's
/// UV; a corner at another vertex keeps the target's own UV (`own`, may be null or untextured)
/// if it had one. A border face (valid and NCZ corners) whose NCZ corners have no own UV gives
/// them the mean of its transferred UVs, so every valid vertex keeps its UV on every face around
/// it; a face with no valid corner and no own UVs is left untextured. A face across a
/// wrapping seam of the cage's chart (u from 0.98 to 0.02) has its transferred corners shifted by
/// whole numbers next to its first one (the same texels on a repeating texture); a face whose
/// corners land on different islands of an atlas is interpolated across the atlas (a limit of
/// per-vertex UVs).
TexturedMesh textured_target(const Mesh& target, const Eigen::MatrixX2d& uv, const std::vector<char>& valid,
                             const TexturedMesh* own, TexturedTargetStats* stats = nullptr);

}  // namespace sd
