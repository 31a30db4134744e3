// The only translation unit of sd::core that includes CGAL's polygon mesh processing (slow to
// compile): exact-predicate self-intersection and mesh–mesh intersection tests.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/box_intersection_d.h>
#include <sd/core/cage/push_out.h>
#include <sd/core/cage/verify.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/winding.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "filters.h"

namespace sd {
namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using SM = CGAL::Surface_mesh<K::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

// Builds a CGAL surface mesh; faces CGAL refuses (non-manifold configurations) are reported.
bool to_surface_mesh(const Mesh& m, SM& out) {
  std::vector<SM::Vertex_index> vs;
  vs.reserve(m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    vs.push_back(out.add_vertex(K::Point_3(m.V(i, 0), m.V(i, 1), m.V(i, 2))));
  bool all = true;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    all &= out.add_face(vs[m.F(f, 0)], vs[m.F(f, 1)], vs[m.F(f, 2)]) != SM::null_face();
  return all;
}

K::Triangle_3 triangle(const Mesh& m, Eigen::Index f) {
  auto p = [&](int k) { return K::Point_3(m.V(m.F(f, k), 0), m.V(m.F(f, k), 1), m.V(m.F(f, k), 2)); };
  return K::Triangle_3(p(0), p(1), p(2));
}
}  // namespace

bool triangles_intersect_exact(const double a[9], const double b[9]) {
  // Separated by a plane: one triangle's corners certainly strictly on one side of the other's
  // (certain signs are exact; a degenerate triangle never gives one). Most candidate pairs end
  // here, before CGAL's test.
  auto separated = [](const double* t, const double* u) {
    const int s = cage_internal::orient3d_certain(t, t + 3, t + 6, u);
    return s != 0 && cage_internal::orient3d_certain(t, t + 3, t + 6, u + 3) == s &&
           cage_internal::orient3d_certain(t, t + 3, t + 6, u + 6) == s;
  };
  if (separated(a, b) || separated(b, a)) return false;
  // Degenerate triangles violate do_intersect's precondition; a float area test rules out the
  // clearly degenerate ones cheaply, the exact test the rest.
  auto area2 = [](const double* t) {
    const double ux = t[3] - t[0], uy = t[4] - t[1], uz = t[5] - t[2];
    const double vx = t[6] - t[0], vy = t[7] - t[1], vz = t[8] - t[2];
    const double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
    return cx * cx + cy * cy + cz * cz;
  };
  const K::Triangle_3 ta(K::Point_3(a[0], a[1], a[2]), K::Point_3(a[3], a[4], a[5]), K::Point_3(a[6], a[7], a[8]));
  const K::Triangle_3 tb(K::Point_3(b[0], b[1], b[2]), K::Point_3(b[3], b[4], b[5]), K::Point_3(b[6], b[7], b[8]));
  const bool da = area2(a) == 0 && ta.is_degenerate(), db = area2(b) == 0 && tb.is_degenerate();
  if (!da && !db) return CGAL::do_intersect(ta, tb);
  // A degenerate triangle (messy input has them) is the segment between its two farthest points,
  // or a point: it still counts where it touches.
  auto span = [](const K::Triangle_3& t, K::Point_3& p, K::Point_3& q) {
    p = t[0], q = t[1];
    for (int i = 0; i < 3; ++i)
      for (int j = i + 1; j < 3; ++j)
        if (CGAL::compare_squared_distance(t[i], t[j], CGAL::squared_distance(p, q)) == CGAL::LARGER)
          p = t[i], q = t[j];
    return p != q;
  };
  K::Point_3 p, q, r, s;
  if (da && db) {
    const bool sa = span(ta, p, q), sb = span(tb, r, s);
    if (sa && sb) return CGAL::do_intersect(K::Segment_3(p, q), K::Segment_3(r, s));
    if (sa) return K::Segment_3(p, q).has_on(r);
    if (sb) return K::Segment_3(r, s).has_on(p);
    return p == r;
  }
  const K::Triangle_3& full = da ? tb : ta;
  if (span(da ? ta : tb, p, q)) return CGAL::do_intersect(full, K::Segment_3(p, q));
  return full.has_on(p);
}

bool triangles_meet_beyond_shared_vertex(const double a[9], const double b[9]) {
  const K::Point_3 s(a[0], a[1], a[2]), a1(a[3], a[4], a[5]), a2(a[6], a[7], a[8]);
  const K::Point_3 b1(b[3], b[4], b[5]), b2(b[6], b[7], b[8]);
  const K::Triangle_3 ta(s, a1, a2), tb(s, b1, b2);
  if (ta.is_degenerate() || tb.is_degenerate()) return true;
  if (CGAL::orientation(s, a1, a2, b1) == CGAL::COPLANAR && CGAL::orientation(s, a1, a2, b2) == CGAL::COPLANAR) {
    // Coplanar: they meet beyond s exactly when their angular sectors at s overlap, i.e. a
    // boundary ray of one lies inside the other's sector (or along one of its boundary rays).
    auto ray_in_sector = [&](const K::Point_3& p, const K::Point_3& q, const K::Point_3& r) {
      // Is the ray s→r inside the closed sector spanned by s→p and s→q (without being opposite)?
      const auto op = CGAL::coplanar_orientation(s, p, q, r), oq = CGAL::coplanar_orientation(s, q, p, r);
      if (op == CGAL::POSITIVE && oq == CGAL::POSITIVE) return true;
      // Collinear with a boundary ray: inside when it points the same way.
      if (op == CGAL::COLLINEAR && CGAL::angle(p, s, r) == CGAL::ACUTE) return true;
      if (oq == CGAL::COLLINEAR && CGAL::angle(q, s, r) == CGAL::ACUTE) return true;
      return false;
    };
    return ray_in_sector(a1, a2, b1) || ray_in_sector(a1, a2, b2) || ray_in_sector(b1, b2, a1) ||
           ray_in_sector(b1, b2, a2);
  }
  // Away from s, the triangles meet iff an edge opposite s crosses the other triangle.
  return CGAL::do_intersect(K::Segment_3(a1, a2), tb) || CGAL::do_intersect(K::Segment_3(b1, b2), ta);
}

bool triangles_fold_on_shared_edge(const double a[9], const double b[9]) {
  const K::Point_3 p(a[0], a[1], a[2]), q(a[3], a[4], a[5]), x(a[6], a[7], a[8]), y(b[6], b[7], b[8]);
  if (CGAL::orientation(p, q, x, y) != CGAL::COPLANAR) return false;
  // Coplanar: a fold when x and y lie on the same side of the line pq inside that plane.
  const K::Vector_3 n = CGAL::cross_product(q - p, x - p);
  return CGAL::orientation(p, q, p + n, x) == CGAL::orientation(p, q, p + n, y);
}

namespace {
using cage_internal::certainly_proper;
using cage_internal::orient3d_certain;

// True when the points `q` (count n) certainly lie strictly on one side of the plane of `t`.
bool certainly_one_side(const double* t, const double* const* q, int n) {
  int side = 0;
  for (int i = 0; i < n; ++i) {
    const int o = orient3d_certain(t, t + 3, t + 6, q[i]);
    if (o == 0 || (side != 0 && o != side)) return false;
    side = o;
  }
  return true;
}
}  // namespace

bool faces_conflict(const int va[3], const double pa[9], const int vb[3], const double pb[9]) {
  int sa[3], sb[3], ns = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (va[i] == vb[j]) {
        sa[ns] = i;
        sb[ns] = j;
        ++ns;
      }
  if (ns == 0) {
    // One triangle strictly on one side of the other's plane (which a certain sign shows to be
    // a proper plane): disjoint. Most box-overlapping pairs end here without the exact kernel.
    const double* qa[3] = {pa, pa + 3, pa + 6};
    const double* qb[3] = {pb, pb + 3, pb + 6};
    if (certainly_one_side(pa, qb, 3) || certainly_one_side(pb, qa, 3)) return false;
    return triangles_intersect_exact(pa, pb);
  }
  // The shared vertices first (in the same order in both), then the others.
  auto reorder = [](const double* p, const int* first, int nfirst, double* out) {
    int order[3], n = 0;
    for (int i = 0; i < nfirst; ++i) order[n++] = first[i];
    for (int i = 0; i < 3; ++i)
      if (std::find(order, order + n, i) == order + n) order[n++] = i;
    for (int i = 0; i < 3; ++i)
      for (int c = 0; c < 3; ++c) out[3 * i + c] = p[3 * order[i] + c];
  };
  double ra[9], rb[9];
  reorder(pa, sa, ns, ra);
  reorder(pb, sb, ns, rb);
  if (ns == 1) {
    // The other triangle's far vertices strictly on one side of this one's plane: they meet at
    // the shared vertex only (both must be proper: the exact test counts a degenerate one).
    const double* qa[2] = {ra + 3, ra + 6};
    const double* qb[2] = {rb + 3, rb + 6};
    if ((certainly_one_side(ra, qb, 2) || certainly_one_side(rb, qa, 2)) && certainly_proper(ra) &&
        certainly_proper(rb))
      return false;
    return triangles_meet_beyond_shared_vertex(ra, rb);
  }
  if (ns == 2) {
    if (orient3d_certain(ra, ra + 3, ra + 6, rb + 6) != 0) return false;  // not coplanar: no fold
    return triangles_fold_on_shared_edge(ra, rb);
  }
  return true;  // the same triangle twice
}

std::vector<int> cage_faces_meeting_input(const Mesh& cage, const Mesh& input) {
  using Box =
      CGAL::Box_intersection_d::Box_with_handle_d<double, 3, std::size_t, CGAL::Box_intersection_d::ID_EXPLICIT>;
  std::vector<K::Triangle_3> tc, ti;
  std::vector<Box> bc, bi;
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
    tc.push_back(triangle(cage, f));
    bc.emplace_back(tc.back().bbox(), static_cast<std::size_t>(f));
  }
  for (Eigen::Index f = 0; f < input.F.rows(); ++f) {
    ti.push_back(triangle(input, f));
    bi.emplace_back(ti.back().bbox(), static_cast<std::size_t>(f));
  }
  std::vector<char> hit(cage.F.rows(), 0);
  CGAL::box_intersection_d(bc.begin(), bc.end(), bi.begin(), bi.end(), [&](const Box& a, const Box& b) {
    const std::size_t fc = a.handle(), fi = b.handle();
    if (hit[fc]) return;
    double u[9], w[9];
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) u[3 * k + c] = tc[fc][k][c], w[3 * k + c] = ti[fi][k][c];
    if (triangles_intersect_exact(u, w)) hit[fc] = 1;  // degenerate input faces count as segments
  });
  std::vector<int> out;
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f)
    if (hit[f]) out.push_back(static_cast<int>(f));
  return out;
}

std::size_t push_out_meeting_faces(Mesh& cage, const Mesh& input, double distance, int rounds) {
  std::size_t pushes = 0;
  auto self_intersects = [](const Mesh& m) {
    SM sm;
    return !to_surface_mesh(m, sm) || PMP::does_self_intersect(sm);
  };
  const bool was_clean = !self_intersects(cage);
  for (int round = 0; round < rounds; ++round) {
    const std::vector<int> faces = cage_faces_meeting_input(cage, input);
    if (faces.empty()) break;
    const Eigen::MatrixX3d fn = face_normals(cage);
    Eigen::MatrixX3d shift = Eigen::MatrixX3d::Zero(cage.V.rows(), 3);
    for (int f : faces)
      for (int k = 0; k < 3; ++k) shift.row(cage.F(f, k)) += fn.row(f);
    for (Eigen::Index v = 0; v < cage.V.rows(); ++v) {
      const double len = shift.row(v).norm();
      if (len > 0) shift.row(v) /= len;
    }
    // A push must not make a clean cage intersect itself (thin parts): halve it until it does
    // not, and give up on this round's push after a few halvings.
    bool applied = false;
    for (double d = distance; d >= distance / 16; d *= 0.5) {
      Mesh trial = cage;
      trial.V += d * shift;
      if (!was_clean || !self_intersects(trial)) {
        cage = std::move(trial);
        applied = true;
        break;
      }
    }
    if (!applied) break;
    pushes += faces.size();
  }
  return pushes;
}

std::string CageVerification::verdict() const {
  if (!closed) return "cage is not closed";
  if (!manifold) return "cage is not manifold";
  if (!outward) return "cage is not consistently outward oriented";
  if (self_intersecting) return "cage intersects itself";
  if (intersects_input) return "cage intersects (or touches) the input";
  if (vertices_outside) return std::to_string(vertices_outside) + " input vertices lie outside the cage";
  return "all guarantees hold";
}

std::optional<std::pair<int, int>> first_self_intersection(const Mesh& mesh) {
  SM sm;
  if (mesh.F.rows() == 0 || !to_surface_mesh(mesh, sm)) return std::nullopt;
  std::vector<std::pair<SM::Face_index, SM::Face_index>> pairs;
  PMP::self_intersections(sm, std::back_inserter(pairs));
  if (pairs.empty()) return std::nullopt;
  // Faces were added in the mesh's order, so their indices are the mesh's.
  std::pair<int, int> first{static_cast<int>(mesh.F.rows()), 0};
  for (const auto& [a, b] : pairs) {
    const int i = static_cast<int>(a.idx()), j = static_cast<int>(b.idx());
    const std::pair<int, int> q{std::min(i, j), std::max(i, j)};
    if (q < first) first = q;
  }
  return first;
}

CageVerification verify_cage(const Mesh& cage, const Mesh& input) {
  CageVerification v;
  const MeshReport r = check_mesh(cage);
  v.closed = r.closed();
  v.manifold = r.manifold();
  v.outward = r.oriented() && r.signed_volume > 0;
  SM sc;
  if (to_surface_mesh(cage, sc)) v.self_intersecting = PMP::does_self_intersect(sc);
  // Face pairs through CGAL's box intersection and exact triangle tests (degenerate input faces
  // count as the segments they are) — the same test the push-out and the tightening use.
  v.intersects_input = !cage_faces_meeting_input(cage, input).empty();
  // Enclosure: winding number ≥ ½, or on the surface (which the intersection test then reports).
  // Only vertices that belong to a face count (stray vertices are not part of the input surface).
  std::vector<char> used(input.V.rows(), 0);
  for (Eigen::Index f = 0; f < input.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[input.F(f, k)] = 1;
  const Eigen::VectorXd w = winding_numbers(cage, input.V);
  for (Eigen::Index i = 0; i < w.size(); ++i) v.vertices_outside += used[i] && w(i) < 0.5;
  return v;
}

}  // namespace sd
