// The exact parts of 2D cage building: constrained Delaunay triangulation for CSIR and the
// exact-predicate verification. The only CGAL translation unit of the 2D cage code.
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <sd/core/polygon/cage2d.h>

#include <algorithm>
#include <deque>

namespace sd {

namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using P2 = K::Point_2;
using S2 = K::Segment_2;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<int, K>;
using Fb0 = CGAL::Constrained_triangulation_face_base_2<K, CGAL::Triangulation_face_base_with_info_2<int, K>>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb0>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;

P2 pt(const Eigen::Vector2d& v) { return P2(v.x(), v.y()); }

// Triangulates the polygon and marks interior faces (info 1) by flooding across constraints.
bool triangulate(const std::vector<Eigen::Vector2d>& loop, CDT& cdt, std::vector<CDT::Vertex_handle>& vh) {
  vh.clear();
  for (std::size_t i = 0; i < loop.size(); ++i) {
    vh.push_back(cdt.insert(pt(loop[i])));
    vh.back()->info() = static_cast<int>(i);
  }
  if (cdt.number_of_vertices() != loop.size()) return false;  // repeated points
  for (std::size_t i = 0; i < loop.size(); ++i) cdt.insert_constraint(vh[i], vh[(i + 1) % loop.size()]);
  if (cdt.number_of_vertices() != loop.size()) return false;  // constraints crossed: not simple
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::deque<std::pair<CDT::Face_handle, int>> queue{{cdt.infinite_face(), 0}};
  while (!queue.empty()) {
    auto [f, level] = queue.front();
    queue.pop_front();
    if (f->info() != -1) continue;
    f->info() = level;
    for (int k = 0; k < 3; ++k) {
      CDT::Face_handle n = f->neighbor(k);
      if (n->info() == -1) queue.emplace_back(n, cdt.is_constrained(CDT::Edge(f, k)) ? 1 - level : level);
    }
  }
  return true;
}
}  // namespace

namespace detail {

bool interior_point(const std::vector<Eigen::Vector2d>& loop, Eigen::Vector2d& p) {
  CDT cdt;
  std::vector<CDT::Vertex_handle> vh;
  if (loop.size() < 3 || !triangulate(loop, cdt, vh)) return false;
  double best = -1;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info() != 1) continue;
    const P2 a = f->vertex(0)->point(), b = f->vertex(1)->point(), c = f->vertex(2)->point();
    const double area = std::abs(CGAL::area(a, b, c));
    if (area > best) {
      best = area;
      p = Eigen::Vector2d((a.x() + b.x() + c.x()) / 3, (a.y() + b.y() + c.y()) / 3);
    }
  }
  return best > 0;
}

bool csir_broken_lines(const std::vector<Eigen::Vector2d>& boundary, std::size_t pd, const std::vector<double>& ts,
                       std::vector<std::vector<Eigen::Vector2d>>& lines) {
  const std::size_t n = boundary.size();
  lines.assign(ts.size(), {});
  if (n < 3 || pd == 0 || pd >= n) return false;
  CDT cdt;
  std::vector<CDT::Vertex_handle> vh;
  if (!triangulate(boundary, cdt, vh)) return false;
  // Sides: V_l = boundary(0, pd) (counter-clockwise from p_u to p_d), V_r = boundary(pd, n).
  auto side = [&](int i) {
    return i == 0 ? 0 : static_cast<std::size_t>(i) == pd ? 3 : static_cast<std::size_t>(i) < pd ? 1 : 2;
  };
  const Eigen::Vector2d pu = boundary[0], pdp = boundary[pd];
  // (p_u, p_d) an edge of the triangulation: R runs through the triangles on its sides (a point
  // a third of the way to the opposite vertex), so the two lines stay apart.
  CDT::Face_handle fe;
  int ie;
  if (cdt.is_edge(vh[0], vh[pd], fe, ie)) {
    const CDT::Face_handle g = fe->neighbor(ie);
    Eigen::Vector2d on_l = Eigen::Vector2d::Constant(NAN), on_r = on_l;
    for (CDT::Face_handle f : {fe, g}) {
      if (cdt.is_infinite(f) || f->info() != 1) continue;
      int third = -1;
      for (int k = 0; k < 3; ++k)
        if (f->vertex(k) != vh[0] && f->vertex(k) != vh[pd]) third = f->vertex(k)->info();
      const Eigen::Vector2d m = (0.5 * (pu + pdp)) * (2.0 / 3.0) + boundary[static_cast<std::size_t>(third)] / 3.0;
      (side(third) == 1 ? on_l : on_r) = m;
    }
    // A side without a triangle is the boundary edge (p_u, p_d) itself: that line is the segment.
    for (std::size_t k = 0; k < ts.size(); ++k) {
      const Eigen::Vector2d& m = ts[k] < 0.5 ? on_l : on_r;
      lines[k].clear();
      if (!std::isnan(m.x())) lines[k].push_back(m);
    }
    return !(std::isnan(on_l.x()) && std::isnan(on_r.x()));
  }
  // The strip: start in the triangle at p_u with one vertex on each side.
  CDT::Face_handle cur;
  int l = -1, r = -1;
  CDT::Face_circulator fc = cdt.incident_faces(vh[0]), done = fc;
  do {
    if (cdt.is_infinite(fc) || fc->info() != 1) continue;
    const int k = fc->index(vh[0]);
    const int a = fc->vertex(CDT::ccw(k))->info(), b = fc->vertex(CDT::cw(k))->info();
    if (side(a) == 2 && side(b) == 1) cur = fc, r = a, l = b;
    if (side(a) == 1 && side(b) == 2) cur = fc, l = a, r = b;
  } while (++fc != done && r < 0);
  if (r < 0) return false;
  for (std::size_t guard = 0; guard <= 2 * n; ++guard) {
    for (std::size_t k = 0; k < ts.size(); ++k)
      lines[k].push_back(boundary[static_cast<std::size_t>(l)] * (1 - ts[k]) +
                         boundary[static_cast<std::size_t>(r)] * ts[k]);
    // Cross the edge (l, r) into the next triangle Δ l p r.
    const int kl = cur->index(vh[static_cast<std::size_t>(l)]), kr = cur->index(vh[static_cast<std::size_t>(r)]);
    const int opp = 3 - kl - kr;
    const CDT::Face_handle next = cur->neighbor(opp);
    if (cdt.is_infinite(next) || next->info() != 1) return false;
    const int p = next->vertex(next->index(cur))->info();
    cur = next;
    if (side(p) == 3) return true;
    if (side(p) == 1)
      l = p;
    else if (side(p) == 2)
      r = p;
    else
      return false;
  }
  return false;
}

}  // namespace detail

namespace {
bool segments_meet(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  if (std::max(a.x(), b.x()) < std::min(c.x(), d.x()) || std::max(c.x(), d.x()) < std::min(a.x(), b.x()) ||
      std::max(a.y(), b.y()) < std::min(c.y(), d.y()) || std::max(c.y(), d.y()) < std::min(a.y(), b.y()))
    return false;
  return CGAL::do_intersect(S2(pt(a), pt(b)), S2(pt(c), pt(d)));
}

// Consecutive edges (a→s, s→b) overlap beyond s when collinear and pointing the same way.
bool folds(const Eigen::Vector2d& a, const Eigen::Vector2d& s, const Eigen::Vector2d& b) {
  return CGAL::orientation(pt(a), pt(s), pt(b)) == CGAL::COLLINEAR && (a - s).dot(b - s) > 0;
}
}  // namespace

std::size_t polygon_self_crossings(const Polygon2& p) {
  const Eigen::Index n = p.size();
  std::size_t count = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (folds(p.V.row((i + n - 1) % n), p.V.row(i), p.V.row((i + 1) % n))) ++count;
    for (Eigen::Index j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;
      if (segments_meet(p.V.row(i), p.V.row((i + 1) % n), p.V.row(j), p.V.row((j + 1) % n))) ++count;
    }
  }
  return count;
}

PolygonCageCheck verify_polygon_cage(const Polygon2& cage, const Polygon2& model) {
  PolygonCageCheck c;
  c.self_crossings = polygon_self_crossings(cage);
  c.simple = c.self_crossings == 0 && cage.size() >= 3;
  c.ccw = signed_area(cage) > 0;
  c.touches_model = false;
  for (Eigen::Index i = 0; i < cage.size() && !c.touches_model; ++i)
    for (Eigen::Index j = 0; j < model.size() && !c.touches_model; ++j)
      c.touches_model = segments_meet(cage.V.row(i), cage.V.row((i + 1) % cage.size()), model.V.row(j),
                                      model.V.row((j + 1) % model.size()));
  if (c.simple) {
    CGAL::Polygon_2<K> poly;
    for (Eigen::Index i = 0; i < cage.size(); ++i) poly.push_back(pt(cage.V.row(i)));
    for (Eigen::Index j = 0; j < model.size(); ++j)
      if (poly.bounded_side(pt(model.V.row(j))) != CGAL::ON_BOUNDED_SIDE) ++c.model_vertices_outside;
  } else {
    c.model_vertices_outside = 0;  // not defined for a self-crossing cage; `simple` already fails
  }
  return c;
}

std::string PolygonCageCheck::verdict() const {
  if (!simple) return "cage crosses itself (" + std::to_string(self_crossings) + " crossing edge pairs)";
  if (!ccw) return "cage is not counter-clockwise";
  if (touches_model) return "cage meets the model";
  if (model_vertices_outside) return std::to_string(model_vertices_outside) + " model vertices outside the cage";
  return "all guarantees hold";
}

}  // namespace sd
