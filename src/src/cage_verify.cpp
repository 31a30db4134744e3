// The only translation unit of sd::core that includes CGAL's polygon mesh processing (slow to
// compile): exact-predicate self-intersection and mesh–mesh intersection tests.
#include <sd/core/cage_verify.h>
#include <sd/core/geometry.h>
#include <sd/core/mesh_check.h>
#include <sd/core/winding.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/intersection.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <cmath>
#include <vector>

namespace sd {
namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using SM = CGAL::Surface_mesh<K::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

// Builds a CGAL surface mesh; faces CGAL refuses (non-manifold configurations) are reported.
bool to_surface_mesh(const Mesh& m, SM& out) {
  std::vector<SM::Vertex_index> vs;
  vs.reserve(m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) vs.push_back(out.add_vertex(K::Point_3(m.V(i, 0), m.V(i, 1), m.V(i, 2))));
  bool all = true;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    all &= out.add_face(vs[m.F(f, 0)], vs[m.F(f, 1)], vs[m.F(f, 2)]) != SM::null_face();
  return all;
}

// Triangle soup intersection for inputs CGAL cannot hold as a surface mesh: every input face
// against every cage face through exact predicates.
bool soup_intersects(const Mesh& a, const Mesh& b) {
  std::vector<K::Triangle_3> ta, tb;
  auto tri = [](const Mesh& m, Eigen::Index f) {
    auto p = [&](int k) { return K::Point_3(m.V(m.F(f, k), 0), m.V(m.F(f, k), 1), m.V(m.F(f, k), 2)); };
    return K::Triangle_3(p(0), p(1), p(2));
  };
  for (Eigen::Index f = 0; f < a.F.rows(); ++f) ta.push_back(tri(a, f));
  for (Eigen::Index f = 0; f < b.F.rows(); ++f) tb.push_back(tri(b, f));
  for (const auto& x : ta) {
    const auto bx = x.bbox();
    for (const auto& y : tb)
      if (CGAL::do_overlap(bx, y.bbox()) && !x.is_degenerate() && !y.is_degenerate() && CGAL::do_intersect(x, y))
        return true;
  }
  return false;
}
}  // namespace

std::string CageVerification::verdict() const {
  if (!closed) return "cage is not closed";
  if (!manifold) return "cage is not manifold";
  if (!outward) return "cage is not consistently outward oriented";
  if (self_intersecting) return "cage intersects itself";
  if (intersects_input) return "cage intersects (or touches) the input";
  if (vertices_outside) return std::to_string(vertices_outside) + " input vertices lie outside the cage";
  return "all guarantees hold";
}

CageVerification verify_cage(const Mesh& cage, const Mesh& input) {
  CageVerification v;
  const MeshReport r = check_mesh(cage);
  v.closed = r.closed();
  v.manifold = r.manifold();
  v.outward = r.oriented() && r.signed_volume > 0;
  SM sc;
  if (to_surface_mesh(cage, sc)) v.self_intersecting = PMP::does_self_intersect(sc);
  SM si;
  if (to_surface_mesh(input, si) && v.manifold) v.intersects_input = PMP::do_intersect(sc, si);
  else v.intersects_input = soup_intersects(cage, input);
  // Enclosure: winding number ≥ ½, or on the surface (which the intersection test then reports).
  const Eigen::VectorXd w = winding_numbers(cage, input.V);
  for (Eigen::Index i = 0; i < w.size(); ++i) v.vertices_outside += w(i) < 0.5;
  return v;
}

}  // namespace sd
