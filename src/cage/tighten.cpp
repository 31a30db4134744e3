// Cage tightening (see cage/tighten.h): the exact sweep test of sweep.h for every trial move.
#include <sd/core/cage/tighten.h>
#include <sd/core/cage/verify.h>
#include <sd/core/mesh/spatial.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <vector>

#include "sweep.h"

namespace sd {

namespace {
using V3 = Eigen::Vector3d;
using cage_internal::Box;

void pack(const V3& a, const V3& b, const V3& c, double out[9]) {
  for (int k = 0; k < 3; ++k) out[k] = a(k), out[3 + k] = b(k), out[6 + k] = c(k);
}
Box box_of(const V3& a, const V3& b, const V3& c) { return {a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c)}; }

// A face of the moved umbrella: the cage face `f` with vertex v (first) replaced by its trial
// position.
struct Tri {
  int f;
  std::array<int, 3> id;  // id[0] == v
  V3 a, b, c;
};

// Tightening one cage against one input: the candidate positions of a vertex and the tests a
// move must pass, each a named predicate.
class Tightener {
 public:
  Tightener(Mesh& cage, const Mesh& input, double gap) : cage_(cage), guard_(input), gap_(gap) {
    vf_.resize(static_cast<std::size_t>(cage.V.rows()));
    for (Eigen::Index f = 0; f < cage.F.rows(); ++f)
      for (int k = 0; k < 3; ++k) vf_[static_cast<std::size_t>(cage.F(f, k))].push_back(static_cast<int>(f));
    update_face_boxes();
  }

  // One round, farthest vertices first; returns the moves made.
  std::size_t round() {
    const Eigen::Index nv = cage_.V.rows();
    std::vector<double> dist(static_cast<std::size_t>(nv));
    std::vector<V3> target(static_cast<std::size_t>(nv));
    for (Eigen::Index v = 0; v < nv; ++v) {
      const MeshIndex::Closest c = index_.closest_point(P(static_cast<int>(v)));
      dist[v] = c.distance;
      target[v] = c.point;
    }
    std::vector<int> order(static_cast<std::size_t>(nv));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return dist[a] > dist[b]; });
    std::size_t moves = 0;
    for (int v : order) {
      if (dist[v] <= 2 * gap_) continue;
      const V3 old = P(v), c = target[v];  // v has not moved since the round began
      const std::vector<V3> trials = trial_positions(v, old, c);
      // One query of the input near every trial's swept region (old, trials, ring).
      Box region{old, old};
      for (const V3& p : trials) region = {region.lo.cwiseMin(p), region.hi.cwiseMax(p)};
      for (int f : vf_[static_cast<std::size_t>(v)])
        for (int k = 0; k < 3; ++k)
          region = {region.lo.cwiseMin(P(cage_.F(f, k))), region.hi.cwiseMax(P(cage_.F(f, k)))};
      guard_.prepare(region);
      for (std::size_t t = 0; t < trials.size(); ++t) {
        const V3& p = trials[t];
        if ((p - c).norm() < gap_) continue;
        // Moves toward the ring must bring the vertex closer to the input.
        if (t >= 3 && !(index_.closest_point(p).distance < dist[v] - gap_)) continue;
        std::vector<Tri> tris;
        if (!moved_umbrella(v, old, p, tris)) continue;
        if (!clear_of_input(tris, old, p)) continue;
        if (!clear_of_cage(tris, v, p)) continue;
        cage_.V.row(v) = p.transpose();
        for (int f : vf_[static_cast<std::size_t>(v)]) update_face_box(f);
        ++moves;
        break;
      }
    }
    guard_.forget();
    return moves;
  }

 private:
  V3 P(int v) const { return cage_.V.row(v).transpose(); }

  // Toward the closest input point by ½, ¼, ⅛, then toward the centroid of the vertex's ring
  // (flattens a spike whose faces cannot swing toward the input).
  std::vector<V3> trial_positions(int v, const V3& old, const V3& closest) const {
    V3 ring = V3::Zero();
    int nring = 0;
    for (int f : vf_[static_cast<std::size_t>(v)])
      for (int k = 0; k < 3; ++k)
        if (cage_.F(f, k) != v) ring += P(cage_.F(f, k)), ++nring;
    ring /= std::max(nring, 1);
    std::vector<V3> trials;
    for (double s : {0.5, 0.25, 0.125}) trials.push_back(old + s * (closest - old));
    for (double s : {0.5, 0.25, 0.125}) trials.push_back(old + s * (ring - old));
    return trials;
  }

  // The umbrella of v with v at p; false when a face would flip or turn sharply (normal within
  // ~78° of its old direction required).
  bool moved_umbrella(int v, const V3& old, const V3& p, std::vector<Tri>& tris) const {
    for (int f : vf_[static_cast<std::size_t>(v)]) {
      int k = 0;
      while (cage_.F(f, k) != v) ++k;
      Tri t{f,
            {v, cage_.F(f, (k + 1) % 3), cage_.F(f, (k + 2) % 3)},
            p,
            P(cage_.F(f, (k + 1) % 3)),
            P(cage_.F(f, (k + 2) % 3))};
      const V3 n_old = (t.b - old).cross(t.c - old), n_new = (t.b - p).cross(t.c - p);
      if (!(n_new.dot(n_old) > 0.2 * n_new.norm() * n_old.norm())) return false;
      tris.push_back(t);
    }
    return true;
  }

  // The new faces meet no input face, and the tetrahedra swept by each face hold no input vertex
  // (cage_internal::SweepGuard): enclosure is kept.
  bool clear_of_input(const std::vector<Tri>& tris, const V3& old, const V3& p) {
    ring_.clear();
    for (const Tri& t : tris) ring_.emplace_back(t.b, t.c);
    return guard_.clear(old, p, ring_, false);
  }

  // The new faces meet no other cage face beyond what they share (faces_conflict: exact, the
  // same test the collapse uses). One pass over the cage faces per trial: cached boxes against
  // the moved umbrella's box first, then per new face.
  bool clear_of_cage(const std::vector<Tri>& tris, int v, const V3& p) const {
    auto pos = [&](int id) { return id == v ? p : P(id); };
    Box ub = box_of(tris[0].a, tris[0].b, tris[0].c);
    std::vector<Box>& bt = tri_boxes_;
    bt.clear();
    for (const Tri& t : tris) {
      bt.push_back(box_of(t.a, t.b, t.c));
      ub = {ub.lo.cwiseMin(bt.back().lo), ub.hi.cwiseMax(bt.back().hi)};
    }
    double a[9], b[9];
    for (Eigen::Index g = 0; g < cage_.F.rows(); ++g) {
      const int gid[3] = {cage_.F(g, 0), cage_.F(g, 1), cage_.F(g, 2)};
      const bool around = gid[0] == v || gid[1] == v || gid[2] == v;
      const Box gb = around ? box_of(pos(gid[0]), pos(gid[1]), pos(gid[2])) : face_box_[static_cast<std::size_t>(g)];
      if (!ub.overlaps(gb)) continue;
      const V3 g0 = pos(gid[0]), g1 = pos(gid[1]), g2 = pos(gid[2]);
      for (std::size_t i = 0; i < tris.size(); ++i) {
        const Tri& t = tris[i];
        if (g == t.f || !bt[i].overlaps(gb)) continue;
        pack(t.a, t.b, t.c, a);
        pack(g0, g1, g2, b);
        if (faces_conflict(t.id.data(), a, gid, b)) return false;
      }
    }
    return true;
  }

  // Boxes of all cage faces (at the start), and of the faces around v after it moved.
  void update_face_boxes() {
    face_box_.resize(static_cast<std::size_t>(cage_.F.rows()));
    for (Eigen::Index f = 0; f < cage_.F.rows(); ++f) update_face_box(static_cast<int>(f));
  }
  void update_face_box(int f) {
    face_box_[static_cast<std::size_t>(f)] = box_of(P(cage_.F(f, 0)), P(cage_.F(f, 1)), P(cage_.F(f, 2)));
  }

  Mesh& cage_;
  cage_internal::SweepGuard guard_;
  const MeshIndex& index_ = guard_.index();
  const double gap_;
  std::vector<std::vector<int>> vf_;  // faces around each cage vertex
  std::vector<std::pair<V3, V3>> ring_;
  std::vector<Box> face_box_;
  mutable std::vector<Box> tri_boxes_;
};

}  // namespace

std::size_t tighten_cage(Mesh& cage, const Mesh& input, double gap, int rounds) {
  if (cage.F.rows() == 0 || input.F.rows() == 0) return 0;
  Tightener t(cage, input, gap);
  std::size_t moves = 0;
  for (int round = 0; round < rounds; ++round) {
    const std::size_t moved = t.round();
    moves += moved;
    if (moved == 0) break;
  }
  return moves;
}

}  // namespace sd
