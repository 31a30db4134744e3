#pragma once
/// \file The edit file (`"splatdeform_edit": 1`): nested-cage and lattice edits of a scene, described
/// in JSON, that splatdeform --edit applies to splats (apply.h), nerfedit to radiance fields
/// (sd/radiance/edit.h) and cagefit fits. A file format like PLY: read_edit_file parses it, resolves
/// its paths relative to the file, loads or builds its cages and checks every edit (NestedCageMap's
/// checks) before any work. Each error is one line naming the file and the JSON path of the problem
/// ("edit.json: edits[0].outer: outer cage does not strictly contain the inner cage (12 of its 40
/// vertices outside)").
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/coords/lattice.h>
#include <sd/core/coords/nested.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/camera.h>
#include <sd/splat/gaussians.h>

#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace sd {

/// One scripted operation of a target: what to move (a region of the inner cage) and how.
struct ScriptedOp {
  Region region;
  CageEdit edit;
};

/// One entry of "edits": a nested-cage edit (inner, outer, target) or a lattice edit.
struct EditEntry {
  std::string where;  ///< "edits[0]"
  std::string name;   ///< the user's name ("lift tail"), or `where`
  Mesh inner, outer;
  Eigen::MatrixX3d target;          ///< the edited inner cage's vertices
  std::vector<ScriptedOp> ops;      ///< when the target was scripted (animations interpolate them)
  std::string inner_rule = "file";  ///< "file", "box", "auto" (built around a part of the scene) or "lattice"
  /// `"lattice": {"nodes": [NX, NY, NZ], "box": …, "basis": …}` instead of inner/outer cages:
  /// `inner` then holds the rest nodes (no faces) and `target` the moved ones.
  std::optional<Lattice> lattice;
  LatticeBasis lattice_basis = LatticeBasis::Trilinear;
  std::string outer_rule;  ///< "file", "box", "offset" or "offset (box: the offset surface was not a valid cage)"
  NestedCageOptions options;
};

/// "render": the views before/after images and animations are rendered from.
struct EditRender {
  std::optional<std::filesystem::path> cameras;  ///< a cameras.json / transforms.json
  int orbit = 8, width = 256, height = 256;      ///< else an orbit of this many views
  std::string up = "y";                          ///< x, y, z, -x, -y or -z (in the file's frame)
  double fov_deg = 40, elevation_deg = 20;
  std::array<float, 3> background{1, 1, 1};
  std::optional<bool> antialiased;  ///< "antialiased": mip-splatting opacity (else the scene's comment)
  /// The orbit's options (count, size, field of view, elevation, up axis).
  OrbitOptions orbit_options() const;
};

/// Most edits one file may chain, and most scripted ops one target may list: each edit binds the
/// scene again, so a file of thousands is a mistake (or an attack), not a workflow.
inline constexpr std::size_t kMaxEdits = 256;
inline constexpr std::size_t kMaxOps = 1024;

/// A whole edit file.
struct EditFile {
  std::filesystem::path file, scene;
  /// "frame": the coordinates the file's numbers are typed in ("file", or "playcanvas" for
  /// SuperSplat's); boxes, regions, ops and the orbit's up are turned into the file's.
  EditFrame frame = EditFrame::File;
  std::vector<EditEntry> edits;
  EditRender render;
  int frames = 0;  ///< animation frames from rest to the full edit (0: none)
};

/// What an inner cage `{"auto": {"region": …, "vertices": N}}` (and a lattice without a box) is
/// built around: the scene's content inside the region as Gaussians (a splat scene's own; a
/// field's occupied cells as small round Gaussians). Given the scene path the file names.
using SceneContent = std::function<Gaussians(const std::filesystem::path& scene, const Region& region)>;

/// Reads and checks an edit file. Throws InvalidInput (one line: file, JSON path, problem).
/// `content` builds auto inner cages (the splat cage builder around the region's content) and
/// puts box-less lattices over the scene's bounds; without it those are errors.
EditFile read_edit_file(const std::filesystem::path& file, const SceneContent& content = {});

/// The Gaussians of `g` whose centres lie in `region` (SceneContent for a splat scene).
Gaussians gaussians_in(const Gaussians& g, const Region& region);

/// The edit file's cameras: its camera file, or an orbit framing `points` (a field's occupied
/// cells; the box corners when it has none).
std::vector<Camera> edit_cameras(const EditFile& edit,
                                 const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& points);

/// The edited inner cage (or lattice nodes) `t` of the way from rest (0) to the full edit (1):
/// scripted operations replayed with their amounts scaled (angles and moves by t, scale factors to
/// the power t, so rotations turn about their centre), a file target by linear interpolation per
/// vertex.
Eigen::MatrixX3d target_at(const EditEntry& entry, double t);

/// The animation times of `frames` frames: k / (frames − 1), k = 0 … frames − 1 (one frame: 1).
double frame_time(int k, int frames);

/// `inner` grown by `distance` along its vertex normals; the box of `inner` grown by `distance`
/// when that surface is not a cage strictly containing `inner` (`rule` says which).
Mesh offset_outer_cage(const Mesh& inner, double distance, std::string& rule);

}  // namespace sd
