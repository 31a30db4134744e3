// Cage tightening (see cage/tighten.h): exact orientation predicates, Embree candidate queries.
#include <sd/core/cage/tighten.h>
#include <sd/core/cage/verify.h>
#include <sd/core/mesh/spatial.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <vector>

namespace sd {

namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using V3 = Eigen::Vector3d;

K::Point_3 kp(const V3& v) { return K::Point_3(v.x(), v.y(), v.z()); }

void pack(const V3& a, const V3& b, const V3& c, double out[9]) {
  for (int k = 0; k < 3; ++k) out[k] = a(k), out[3 + k] = b(k), out[6 + k] = c(k);
}

// q in the closed tetrahedron (a, b, c, d)? Degenerate tetrahedra hold nothing.
bool in_tetrahedron(const V3& q, const V3& a, const V3& b, const V3& c, const V3& d) {
  const auto o = CGAL::orientation(kp(a), kp(b), kp(c), kp(d));
  if (o == CGAL::COPLANAR) return false;
  const K::Point_3 P = kp(q), A = kp(a), B = kp(b), C = kp(c), D = kp(d);
  return CGAL::orientation(P, B, C, D) != -o && CGAL::orientation(A, P, C, D) != -o && CGAL::orientation(A, B, P, D) != -o &&
         CGAL::orientation(A, B, C, P) != -o;
}

struct Box {
  V3 lo, hi;
  bool overlaps(const Box& o) const { return (lo.array() <= o.hi.array()).all() && (o.lo.array() <= hi.array()).all(); }
};
Box box_of(const V3& a, const V3& b, const V3& c) { return {a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c)}; }
}  // namespace

std::size_t tighten_cage(Mesh& cage, const Mesh& input, double gap, int rounds) {
  if (cage.F.rows() == 0 || input.F.rows() == 0) return 0;
  const MeshIndex index(input);
  const Eigen::Index nv = cage.V.rows(), nf = cage.F.rows();
  std::vector<std::vector<int>> vf(static_cast<std::size_t>(nv));
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) vf[static_cast<std::size_t>(cage.F(f, k))].push_back(static_cast<int>(f));
  auto P = [&](int v) -> V3 { return cage.V.row(v).transpose(); };
  std::size_t moves = 0;
  std::vector<int> cand;
  for (int round = 0; round < rounds; ++round) {
    std::vector<double> dist(static_cast<std::size_t>(nv));
    std::vector<V3> target(static_cast<std::size_t>(nv));
    for (Eigen::Index v = 0; v < nv; ++v) {
      const MeshIndex::Closest c = index.closest_point(P(static_cast<int>(v)));
      dist[v] = c.distance;
      target[v] = c.point;
    }
    std::vector<int> order(static_cast<std::size_t>(nv));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return dist[a] > dist[b]; });
    std::size_t moved_this_round = 0;
    for (int v : order) {
      if (dist[v] <= 2 * gap) continue;
      const V3 old = P(v);
      const V3 c = target[v];  // v has not moved since the round began
      const std::vector<int>& umb = vf[static_cast<std::size_t>(v)];
      // Candidate moves: toward the closest input point, then toward the centroid of the vertex's
      // ring (flattens a spike whose faces cannot swing toward the input); the first valid one that
      // brings the vertex closer to the input is taken.
      V3 ring = V3::Zero();
      int nring = 0;
      for (int f : umb)
        for (int k = 0; k < 3; ++k)
          if (cage.F(f, k) != v) ring += P(cage.F(f, k)), ++nring;
      ring /= std::max(nring, 1);
      std::vector<V3> trials;
      for (double s : {0.5, 0.25, 0.125}) trials.push_back(old + s * (c - old));
      for (double s : {0.5, 0.25, 0.125}) trials.push_back(old + s * (ring - old));
      for (const V3& p : trials) {
        if ((p - c).norm() < gap) continue;
        if (&p - trials.data() >= 3 && !(index.closest_point(p).distance < dist[v] - gap)) continue;
        // The moved umbrella: faces with v replaced by p, each rotated so v comes first.
        struct Tri {
          int f;
          std::array<int, 3> id;  // id[0] == v
          V3 a, b, c;
        };
        std::vector<Tri> tris;
        bool ok = true;
        V3 lo = old.cwiseMin(p), hi = old.cwiseMax(p);
        for (int f : umb) {
          int k = 0;
          while (cage.F(f, k) != v) ++k;
          Tri t{f, {v, cage.F(f, (k + 1) % 3), cage.F(f, (k + 2) % 3)}, p, P(cage.F(f, (k + 1) % 3)), P(cage.F(f, (k + 2) % 3))};
          const V3 n_old = (t.b - old).cross(t.c - old), n_new = (t.b - p).cross(t.c - p);
          if (!(n_new.dot(n_old) > 0.2 * n_new.norm() * n_old.norm())) ok = false;  // no flip, no sharp turn
          lo = lo.cwiseMin(t.b).cwiseMin(t.c);
          hi = hi.cwiseMax(t.b).cwiseMax(t.c);
          tris.push_back(t);
        }
        if (!ok) continue;
        double buf_a[9], buf_b[9];
        // Against the input: new faces meet no input face; swept tetrahedra hold no input vertex.
        cand.clear();
        const V3 centre = 0.5 * (lo + hi);
        index.faces_near(centre, 0.5 * (hi - lo).norm(), cand);
        for (std::size_t q = 0; q < cand.size() && ok; ++q) {
          const int g = cand[q];
          const V3 x = input.V.row(input.F(g, 0)), y = input.V.row(input.F(g, 1)), z = input.V.row(input.F(g, 2));
          const Box bg = box_of(x, y, z);
          for (const Tri& t : tris) {
            if (box_of(t.a, t.b, t.c).overlaps(bg)) {
              pack(t.a, t.b, t.c, buf_a);
              pack(x, y, z, buf_b);
              if (triangles_intersect_exact(buf_a, buf_b)) {
                ok = false;
                break;
              }
            }
            for (const V3& w : {x, y, z})
              if (in_tetrahedron(w, old, p, t.b, t.c)) {
                ok = false;
                break;
              }
            if (!ok) break;
          }
        }
        if (!ok) continue;
        // Against the other cage faces.
        for (const Tri& t : tris) {
          const Box bt = box_of(t.a, t.b, t.c);
          for (Eigen::Index g = 0; g < nf && ok; ++g) {
            if (g == t.f) continue;
            std::array<int, 3> gid{cage.F(g, 0), cage.F(g, 1), cage.F(g, 2)};
            auto pos = [&](int id) { return id == v ? p : P(id); };
            const Box bg = box_of(pos(gid[0]), pos(gid[1]), pos(gid[2]));
            if (!bt.overlaps(bg)) continue;
            // Shared vertices between t and g.
            std::vector<int> shared;
            for (int a : t.id)
              if (a == gid[0] || a == gid[1] || a == gid[2]) shared.push_back(a);
            if (shared.empty()) {
              pack(t.a, t.b, t.c, buf_a);
              pack(pos(gid[0]), pos(gid[1]), pos(gid[2]), buf_b);
              ok = !triangles_intersect_exact(buf_a, buf_b);
            } else if (shared.size() == 1) {
              const int s0 = shared[0];
              auto rotated = [&](const std::array<int, 3>& id, double out[9]) {
                int k = 0;
                while (id[k] != s0) ++k;
                pack(pos(id[k]), pos(id[(k + 1) % 3]), pos(id[(k + 2) % 3]), out);
              };
              rotated(t.id, buf_a);
              rotated(gid, buf_b);
              ok = !triangles_meet_beyond_shared_vertex(buf_a, buf_b);
            } else if (shared.size() == 2) {
              auto third = [&](const std::array<int, 3>& id) {
                for (int a : id)
                  if (a != shared[0] && a != shared[1]) return a;
                return id[0];
              };
              pack(pos(shared[0]), pos(shared[1]), pos(third(t.id)), buf_a);
              pack(pos(shared[0]), pos(shared[1]), pos(third(gid)), buf_b);
              ok = !triangles_fold_on_shared_edge(buf_a, buf_b);
            } else {
              ok = false;  // duplicate face
            }
          }
          if (!ok) break;
        }
        if (!ok) continue;
        cage.V.row(v) = p.transpose();
        ++moves;
        ++moved_this_round;
        break;
      }
    }
    if (moved_this_round == 0) break;
  }
  return moves;
}

}  // namespace sd
