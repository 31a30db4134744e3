#pragma once
// The nested-cage edit file (`"splatdeform_edit": 1`) that nerfedit and splatdeform --edit read:
// parsed, its paths resolved relative to the file, its cages loaded or built and every edit
// checked (NestedCageMap's checks) before any work. Each error is one line naming the file and
// the JSON path of the problem ("edit.json: edits[0].outer: outer cage does not strictly contain
// the inner cage (12 of its 40 vertices outside)").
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
#include <variant>
#include <vector>

namespace sd::tools {

/// One scripted operation of a target: what to move (a region of the inner cage) and how.
struct EditSpecOp {
  Region region;
  CageEdit edit;
};

struct EditSpecEntry {
  std::string where;  ///< "edits[0]"
  std::string name;   ///< the user's name ("lift tail"), or `where`
  Mesh inner, outer;
  Eigen::MatrixX3d target;          ///< the edited inner cage's vertices
  std::vector<EditSpecOp> ops;      ///< when the target was scripted (animations interpolate them)
  std::string inner_rule = "file";  ///< "file", "box", "auto" (built around a part of the scene) or "lattice"
  /// `"lattice": {"nodes": [NX, NY, NZ], "box": …, "basis": …}` instead of inner/outer cages:
  /// `inner` then holds the rest nodes (no faces) and `target` the moved ones.
  std::optional<Lattice> lattice;
  LatticeBasis lattice_basis = LatticeBasis::Trilinear;
  std::string outer_rule;           ///< "file", "box", "offset" or "offset (box: the offset surface was not a valid cage)"
  NestedCageOptions options;
};

struct EditSpecRender {
  std::optional<std::filesystem::path> cameras;  ///< a cameras.json / transforms.json
  int orbit = 8, width = 256, height = 256;      ///< else an orbit of this many views
  std::string up = "y";
  double fov_deg = 40, elevation_deg = 20;
  std::array<float, 3> background{1, 1, 1};
  std::optional<bool> antialiased;  ///< "antialiased": mip-splatting opacity (else the scene's comment)
};

struct EditSpec {
  std::filesystem::path file, scene;
  /// "frame": the coordinates the file's numbers are typed in ("file", or "playcanvas" for
  /// SuperSplat's); boxes, regions, ops and the orbit's up are turned into the file's.
  EditFrame frame = EditFrame::File;
  std::vector<EditSpecEntry> edits;
  EditSpecRender render;
  int frames = 0;
};

/// What an inner cage `{"auto": {"region": …, "vertices": N}}` is built around: the scene's
/// content inside the region as Gaussians (a splat scene's own; a field's occupied cells as
/// small round Gaussians). Given the scene path the file names.
using SceneContent = std::function<Gaussians(const std::filesystem::path& scene, const Region& region)>;

/// Reads and checks an edit file. Throws InvalidInput (one line: file, JSON path, problem).
/// `content` builds auto inner cages (the splat cage builder around the region's content);
/// without it an auto inner cage is an error.
EditSpec read_edit_spec(const std::filesystem::path& file, const SceneContent& content = {});

/// The Gaussians of `g` whose centres lie in `region` (SceneContent for a splat scene).
Gaussians gaussians_in(const Gaussians& g, const Region& region);

class Progress;

/// The edit file's cameras: its camera file, or an orbit framing `points` (a field's occupied
/// cells; the box corners when it has none).
std::vector<Camera> edit_cameras(const EditSpec& spec, const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& points);

/// The forward maps of `maps` applied to every Gaussian of `g` (centres by f, covariances by
/// J Σ Jᵀ and SH rotated, J the product of the edits' Jacobians); Gaussians nothing moves stay
/// untouched, to the bit. What splatdeform --edit does.
struct SplatEditStats {
  std::size_t moved = 0, inverted = 0;  ///< Gaussians moved; of those, with det J ≤ 0
  double det_min = 1, det_max = 1;
};
SplatEditStats edit_gaussians(Gaussians& g, const std::vector<NestedCageMap>& maps, Progress* bar = nullptr);

/// One edit of a splat scene: a nested-cage map or a lattice map (rest → moved nodes).
struct LatticeStep {
  Lattice lattice;
  LatticeBasis basis = LatticeBasis::Trilinear;
  Eigen::MatrixX3d nodes;
  bool identity = false;  ///< the nodes are the rest nodes: nothing moves
  /// f(x) and its Jacobian; x outside the box is kept (J = I).
  Eigen::Vector3d forward(const Eigen::Vector3d& x, Eigen::Matrix3d* J) const;
};
using EditStep = std::variant<NestedCageMap, LatticeStep>;
/// Every edit of the file at animation time t, cages and lattices, in order.
std::vector<EditStep> edit_chain(const EditSpec& spec, double t = 1);
/// edit_gaussians through a chain of cage and lattice edits.
SplatEditStats edit_gaussians(Gaussians& g, const std::vector<EditStep>& steps, Progress* bar = nullptr);

/// The edited inner cage `t` of the way from rest (0) to the full edit (1): scripted operations
/// replayed with their amounts scaled (angles and moves by t, scale factors to the power t, so
/// rotations turn about their centre), a file target by linear interpolation per vertex.
Eigen::MatrixX3d target_at(const EditSpecEntry& entry, double t);

/// The maps of every edit at animation time t (1: the file's edit). Throws InvalidInput naming
/// the edit and the time when an intermediate cage fails the checks, or for a lattice edit (only
/// splat scenes take those: edit_chain).
std::vector<NestedCageMap> edit_maps(const EditSpec& spec, double t = 1);

/// The animation times of `frames` frames: k / (frames − 1), k = 0 … frames − 1 (one frame: 1).
double frame_time(int k, int frames);

/// `--frame-range A:B`: frames A … B − 1 of `frames` ("" is all of them). Throws InvalidInput.
std::pair<int, int> parse_frame_range(const std::string& range, int frames);

/// `inner` grown by `distance` along its vertex normals; the box of `inner` grown by `distance`
/// when that surface is not a cage strictly containing `inner` (rule says which).
Mesh offset_outer_cage(const Mesh& inner, double distance, std::string& rule);

}  // namespace sd::tools
