#pragma once
// Internal to the cage builders (simplify.cpp, tighten.cpp): the exact test that moving one cage
// vertex keeps the input enclosed and untouched.
//
// A vertex moving in a straight line from `old` to `p` sweeps, with each face (v, b, c) of its
// umbrella, exactly the tetrahedron (old, p, b, c). The input stays inside the cage and off it
// when no input vertex lies in a swept tetrahedron and no input face meets a moved face
// (p, b, c): an input face reaching into the swept region without a vertex inside would have to
// cross its boundary — the old umbrella (clear of the input before the move), the new one
// (tested), or, where the tetrahedra fold over each other, a side triangle (old, p, u) of a ring
// vertex u (tested when asked).
#include <sd/core/mesh/mesh.h>
#include <sd/core/mesh/spatial.h>

#include <Eigen/Core>
#include <utility>
#include <vector>

namespace sd::cage_internal {

struct Box {
  Eigen::Vector3d lo, hi;
  bool overlaps(const Box& o) const { return (lo.array() <= o.hi.array()).all() && (o.lo.array() <= hi.array()).all(); }
  bool contains(const Eigen::Vector3d& q) const {
    return (lo.array() <= q.array()).all() && (q.array() <= hi.array()).all();
  }
};

class SweepGuard {
 public:
  explicit SweepGuard(const Mesh& input);
  /// `ring`: the edges (b, c) opposite the moving vertex in its umbrella faces, in the faces'
  /// orientation. `sides`: also test the side triangles (old, p, b) of every ring vertex b.
  bool clear(const Eigen::Vector3d& old, const Eigen::Vector3d& p,
             const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& ring, bool sides);
  /// Collects the input faces near `region` once for several clear() calls whose swept regions
  /// all lie inside it (the trials of one vertex); clear() then filters them instead of querying.
  /// Same answers. `forget()` returns to a query per call.
  void prepare(const Box& region);
  void forget() { prepared_ = false; }
  const MeshIndex& index() const { return index_; }

 private:
  // The input faces whose boxes meet `box`, into cand_ (a uniform grid of the face boxes: an
  // umbrella's box holds far fewer faces than the ball around it that a BVH query would take).
  void faces_in(const Box& box);

  const MeshIndex index_;
  // Per input face, packed: its corners (9 doubles) and its box — one or two cache lines per
  // candidate instead of six scattered rows of the column-major V and F.
  std::vector<double> corners_;
  std::vector<Box> face_boxes_;
  // The grid: cells of side cell_ from lo_, dims_ of them per axis; the faces of cell c are
  // cell_faces_[cell_start_[c] .. cell_start_[c + 1]).
  Eigen::Vector3d lo_ = Eigen::Vector3d::Zero();
  double cell_ = 1;
  int dims_[3] = {1, 1, 1};
  std::vector<int> cell_start_, cell_faces_;
  std::vector<int> big_;              // faces over more than 64 cells, outside the grid
  std::vector<unsigned> seen_;        // per face: the query that last took it
  std::vector<unsigned char> owned_;  // per face: bit k set when it is the first face of corner k
  unsigned query_ = 0;
  std::vector<int> cand_;
  bool prepared_ = false;
  Box region_;
  std::vector<Box> boxes_, sweeps_, side_boxes_;
};

}  // namespace sd::cage_internal
