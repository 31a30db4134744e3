#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/texture/ncz_transfer.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>
#include <unordered_map>

#include "near_grid.h"

namespace sd {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Barycentric coordinates of x (projected onto the plane of a, b, c), clamped into the triangle.
Eigen::Vector3d barycentric(const Eigen::Vector3d& x, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
  const Eigen::Vector3d e0 = b - a, e1 = c - a, d = x - a;
  const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1), d20 = d.dot(e0), d21 = d.dot(e1);
  const double den = d00 * d11 - d01 * d01;
  if (!(std::abs(den) > 0)) return Eigen::Vector3d(1, 0, 0);
  double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
  Eigen::Vector3d l(1 - v - w, v, w);
  l = l.cwiseMax(0.0);
  return l / l.sum();
}

Eigen::Vector2d cage_uv(const TexturedMesh& cage, int f, const Eigen::Vector3d& x) {
  const Mesh& m = cage.mesh;
  const Eigen::Vector3d l = barycentric(x, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)));
  return l(0) * cage.uv.row(cage.fuv(f, 0)).transpose() + l(1) * cage.uv.row(cage.fuv(f, 1)).transpose() +
         l(2) * cage.uv.row(cage.fuv(f, 2)).transpose();
}

void check_cage(const TexturedMesh& cage) {
  if (cage.mesh.F.rows() == 0) throw InvalidInput("the cage has no faces");
  if (cage.fuv.rows() != cage.mesh.F.rows()) throw InvalidInput("the cage has no texture coordinates");
  for (Eigen::Index f = 0; f < cage.mesh.F.rows(); ++f)
    if (!cage.face_textured(f))
      throw InvalidInput("cage face " + std::to_string(f) +
                         " has a corner without texture coordinates (every cage face needs them)");
}

}  // namespace

const char* ncz_reason_name(NczReason r) {
  switch (r) {
    case NczReason::Valid:
      return "valid";
    case NczReason::SelfHit:
      return "self_hit";
    case NczReason::CageMiss:
      return "cage_miss";
    case NczReason::Excluded:
      return "excluded";
    case NczReason::SegmentCulled:
      return "segment_culled";
    case NczReason::Unreferenced:
      return "unreferenced";
  }
  return "?";
}

std::size_t NczResult::count(NczReason r) const {
  return static_cast<std::size_t>(std::count(reason.begin(), reason.end(), r));
}

NczCage::NczCage(const TexturedMesh& cage) : cage_(cage) {
  const auto t0 = Clock::now();
  check_cage(cage);
  index_ = std::make_unique<MeshIndex>(cage.mesh);
  near_ = std::make_unique<detail::NearGrid>(cage.mesh, *index_, 64);
  normals_ = face_normals(cage.mesh);
  seconds_ = since(t0);
}

NczCage::~NczCage() = default;

NczResult transfer_texture_ncz(const TexturedMesh& cage, const Mesh& target, const NczOptions& o) {
  const NczCage c(cage);
  NczResult r = c.transfer(target, o);
  r.seconds.index += c.seconds();
  r.seconds.total += c.seconds();
  return r;
}

Eigen::MatrixX2d transfer_texture_naive(const TexturedMesh& cage, const Mesh& target) {
  return NczCage(cage).naive(target);
}

NczResult NczCage::transfer(const Mesh& target, const NczOptions& o) const {
  const auto t0 = Clock::now();
  const TexturedMesh& cage = cage_;
  if (target.F.rows() == 0) throw InvalidInput("the target has no faces");
  if (!o.face_segments.empty() && static_cast<Eigen::Index>(o.face_segments.size()) != target.F.rows())
    throw InvalidInput(std::to_string(o.face_segments.size()) + " segment labels for " +
                       std::to_string(target.F.rows()) + " target faces");
  if (!o.excluded_cage_faces.empty() && static_cast<Eigen::Index>(o.excluded_cage_faces.size()) != cage.mesh.F.rows())
    throw InvalidInput(std::to_string(o.excluded_cage_faces.size()) + " exclusion flags for " +
                       std::to_string(cage.mesh.F.rows()) + " cage faces");
  if (!(o.threshold >= 0 && o.threshold <= 1)) throw InvalidInput("the segment threshold must lie in [0, 1]");
  const Eigen::Index nv = target.V.rows(), nf = target.F.rows();

  // Index: the target's BVH and vertex → faces lists.
  const MeshIndex& cage_index = *index_;
  const MeshIndex self_index(target, true);
  const Eigen::MatrixX3d& cage_normals = normals_;
  std::vector<int> start(static_cast<std::size_t>(nv) + 1, 0), incident(static_cast<std::size_t>(3 * nf));
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) ++start[static_cast<std::size_t>(target.F(f, k)) + 1];
  for (Eigen::Index v = 0; v < nv; ++v) start[static_cast<std::size_t>(v) + 1] += start[static_cast<std::size_t>(v)];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (Eigen::Index f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        incident[static_cast<std::size_t>(fill[static_cast<std::size_t>(target.F(f, k))]++)] = static_cast<int>(f);
  }
  Eigen::Vector3d lo, hi;
  bounding_box(target, lo, hi);
  const double diag = std::max((hi - lo).norm(), 1e-12);
  const double on_cage = o.on_cage * diag, skip = 1e-6 * diag;
  NczResult r;
  r.reason.assign(static_cast<std::size_t>(nv), NczReason::Unreferenced);
  r.uv = Eigen::MatrixX2d::Zero(nv, 2);
  r.cage_face.assign(static_cast<std::size_t>(nv), -1);
  r.seconds.index = since(t0);

  // Nearest cage triangles.
  auto t1 = Clock::now();
  struct Near {
    int face;
    double side;  // (p − q)·n: < 0 inside, > 0 outside
    double distance;
    Eigen::Vector3d point;
  };
  std::vector<Near> near(static_cast<std::size_t>(nv));
  int hint = -1;  // the previous vertex's face: neighbours in index order are usually neighbours in space
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (start[static_cast<std::size_t>(v)] == start[static_cast<std::size_t>(v) + 1]) continue;
    const Eigen::Vector3d p = target.V.row(v);
    const MeshIndex::Closest c = near_->closest(p, hint);
    hint = c.face;
    near[static_cast<std::size_t>(v)] = {c.face, (p - c.point).dot(cage_normals.row(c.face).transpose()), c.distance,
                                         c.point};
  }
  r.seconds.nearest = since(t1);

  // The self test along the ray, up to tmax: faces around v and hits closer than `skip` are
  // stepped over (restarting just past them).
  auto self_hit = [&](Eigen::Index v, const Eigen::Vector3d& p, const Eigen::Vector3d& dir, double tmax) {
    double travelled = 0;
    for (int tries = 0; tries < 16; ++tries) {
      const MeshIndex::Hit h = self_index.ray(p + travelled * dir, dir, tmax - travelled, tries == 0 ? skip : 0.0);
      if (!h.hit) return false;
      const auto b = incident.begin() + start[static_cast<std::size_t>(v)],
                 e = incident.begin() + start[static_cast<std::size_t>(v) + 1];
      const bool own = std::find(b, e, h.face) != e;
      if (!own && travelled + h.t > skip) return true;
      travelled += h.t + skip;
      if (travelled >= tmax) return false;
    }
    return false;
  };

  t1 = Clock::now();
  for (Eigen::Index v = 0; v < nv; ++v) {
    auto& reason = r.reason[static_cast<std::size_t>(v)];
    if (start[static_cast<std::size_t>(v)] == start[static_cast<std::size_t>(v) + 1]) continue;
    const Near& q = near[static_cast<std::size_t>(v)];
    const Eigen::Vector3d p = target.V.row(v), n = cage_normals.row(q.face).transpose();
    int face = -1;
    Eigen::Vector3d at;
    // Only target hits between the vertex and the cage count: a ray that leaves the cage and
    // meets another part of the target beyond it (an arm, the far side of a concave shape) does
    // not hide the vertex from the cage.
    if (q.distance <= on_cage) {
      // On the cage: the hit is at t = 0; only a fold of the target within the on-cage band hides it.
      if (self_hit(v, p, n, on_cage)) {
        reason = NczReason::SelfHit;
        continue;
      }
      face = q.face, at = q.point;
    } else if (q.side < 0) {
      // Inside: outward along n, up to the cage.
      const MeshIndex::Hit h = cage_index.ray(p, n);
      if (self_hit(v, p, n, h.hit ? h.t : std::numeric_limits<double>::infinity())) {
        reason = NczReason::SelfHit;
        continue;
      }
      if (h.hit) face = h.face, at = p + h.t * n;
    } else {
      // Outside the cage: back along −n; only target hits before the cage count.
      const MeshIndex::Hit h = cage_index.ray(p, -n);
      if (self_hit(v, p, -n, h.hit ? h.t : std::numeric_limits<double>::infinity())) {
        reason = NczReason::SelfHit;
        continue;
      }
      if (h.hit) face = h.face, at = p - h.t * n;
    }
    if (face < 0) {
      reason = NczReason::CageMiss;
      continue;
    }
    r.cage_face[static_cast<std::size_t>(v)] = face;
    if (!o.excluded_cage_faces.empty() && o.excluded_cage_faces[static_cast<std::size_t>(face)]) {
      reason = NczReason::Excluded;
      continue;
    }
    reason = NczReason::Valid;
    r.uv.row(v) = cage_uv(cage, face, at).transpose();
  }
  r.seconds.rays = since(t1);

  // Segments: A_self and A_cage from a third of each face's area per corner.
  t1 = Clock::now();
  std::vector<int> seg_of_face(static_cast<std::size_t>(nf));
  std::unordered_map<int, int> slot;
  std::vector<int> comp;
  if (o.face_segments.empty()) vertex_components(target, comp);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int label = o.face_segments.empty() ? comp[static_cast<std::size_t>(target.F(f, 0))]
                                              : o.face_segments[static_cast<std::size_t>(f)];
    auto [it, fresh] = slot.try_emplace(label, static_cast<int>(r.segments.size()));
    if (fresh) r.segments.push_back({label});
    seg_of_face[static_cast<std::size_t>(f)] = it->second;
  }
  const Eigen::VectorXd areas = face_areas(target);
  for (Eigen::Index f = 0; f < nf; ++f) {
    NczSegment& s = r.segments[static_cast<std::size_t>(seg_of_face[static_cast<std::size_t>(f)])];
    ++s.faces;
    for (int k = 0; k < 3; ++k) {
      const NczReason why = r.reason[static_cast<std::size_t>(target.F(f, k))];
      if (why != NczReason::SelfHit) s.area_self += areas(f) / 3;
      if (why == NczReason::Valid) s.area_cage += areas(f) / 3;
    }
  }
  for (NczSegment& s : r.segments) {
    s.ratio = s.area_self > 0 ? s.area_cage / s.area_self : 0.0;
    s.culled = o.cull_segments && s.ratio < o.threshold;
  }
  for (Eigen::Index f = 0; f < nf; ++f)
    if (r.segments[static_cast<std::size_t>(seg_of_face[static_cast<std::size_t>(f)])].culled)
      for (int k = 0; k < 3; ++k) {
        NczReason& why = r.reason[static_cast<std::size_t>(target.F(f, k))];
        if (why == NczReason::Valid) why = NczReason::SegmentCulled;
      }
  r.seconds.segments = since(t1);
  r.seconds.total = since(t0);
  return r;
}

Eigen::MatrixX2d NczCage::naive(const Mesh& target) const {
  Eigen::MatrixX2d uv(target.V.rows(), 2);
  int hint = -1;
  for (Eigen::Index v = 0; v < target.V.rows(); ++v) {
    const MeshIndex::Closest c = near_->closest(target.V.row(v).transpose(), hint);
    hint = c.face;
    uv.row(v) = cage_uv(cage_, c.face, c.point).transpose();
  }
  return uv;
}

TexturedMesh textured_target(const Mesh& target, const Eigen::MatrixX2d& uv, const std::vector<char>& valid,
                             const TexturedMesh* own, TexturedTargetStats* stats) {
  if (uv.rows() != target.V.rows() || static_cast<Eigen::Index>(valid.size()) != target.V.rows())
    throw InvalidInput("textured_target: one UV and one flag per target vertex are needed");
  const bool has_own = own && own->fuv.rows() == target.F.rows() && own->mesh.V.rows() == target.V.rows();
  TexturedMesh t;
  t.mesh = target;
  // Transferred UVs: one row per (valid vertex, whole-number shift); the target's own after them.
  std::map<std::tuple<int, int, int>, int> rows;
  std::vector<Eigen::Vector2d> out;
  auto row_of = [&](int v, int su, int sv) {
    auto [it, fresh] = rows.try_emplace({v, su, sv}, static_cast<int>(out.size()));
    if (fresh) out.emplace_back(uv(v, 0) + su, uv(v, 1) + sv);
    return it->second;
  };
  t.fuv.resize(target.F.rows(), 3);
  std::vector<std::pair<Eigen::Index, int>> own_corners;  // (face, corner) taking own UVs, filled after
  TexturedTargetStats st;
  for (Eigen::Index f = 0; f < target.F.rows(); ++f) {
    // A face across a wrapping seam (u from 0.98 to 0.02) gets its corners shifted by whole
    // numbers next to its first valid corner: the same texels on a repeating texture.
    int ref = -1, n_valid = 0;
    for (int k = 0; k < 3; ++k)
      if (valid[static_cast<std::size_t>(target.F(f, k))]) {
        if (ref < 0) ref = target.F(f, k);
        ++n_valid;
      }
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) {
      const int v = target.F(f, k);
      t.fuv(f, k) = -1;
      if (!valid[static_cast<std::size_t>(v)]) continue;
      const int su = static_cast<int>(std::lround(uv(ref, 0) - uv(v, 0))),
                sv = static_cast<int>(std::lround(uv(ref, 1) - uv(v, 1)));
      t.fuv(f, k) = row_of(v, su, sv);
      mean += out[static_cast<std::size_t>(t.fuv(f, k))] / n_valid;
    }
    // A border face (valid and NCZ corners): the NCZ corners take the target's own UVs where it
    // has them, else the mean of the face's transferred UVs, so that every valid vertex keeps its
    // UV on every face around it and the cage's texture reaches the edge of the NCZ.
    int mean_row = -1;
    for (int k = 0; k < 3; ++k) {
      if (t.fuv(f, k) >= 0) continue;
      if (has_own && own->fuv(f, k) >= 0) {
        own_corners.emplace_back(f, k);
      } else if (n_valid > 0) {
        if (mean_row < 0) mean_row = static_cast<int>(out.size()), out.push_back(mean);
        t.fuv(f, k) = mean_row;
      }
    }
    if (n_valid == 3)
      ++st.transferred;
    else if (n_valid > 0)
      ++st.border;
  }
  const int n = static_cast<int>(out.size());
  for (const auto& [f, k] : own_corners) t.fuv(f, k) = n + own->fuv(f, k);
  const Eigen::Index own_rows = has_own ? own->uv.rows() : 0;
  t.uv.resize(n + own_rows, 2);
  for (int i = 0; i < n; ++i) t.uv.row(i) = out[static_cast<std::size_t>(i)].transpose();
  if (own_rows) t.uv.bottomRows(own_rows) = own->uv;
  for (Eigen::Index f = 0; f < target.F.rows(); ++f) {
    if (!t.face_textured(f)) {
      t.fuv.row(f).setConstant(-1);
      ++st.untextured;
    }
  }
  // Valid vertices on no textured face: none when every border face is filled as above.
  std::vector<char> on_textured(valid.size(), 0);
  for (Eigen::Index f = 0; f < target.F.rows(); ++f)
    if (t.face_textured(f))
      for (int k = 0; k < 3; ++k) on_textured[static_cast<std::size_t>(target.F(f, k))] = 1;
  for (std::size_t v = 0; v < valid.size(); ++v)
    if (valid[v] && !on_textured[v]) ++st.valid_without_uv;
  if (stats) *stats = st;
  return t;
}

}  // namespace sd
