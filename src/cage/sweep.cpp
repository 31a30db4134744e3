#include "sweep.h"

#include <sd/core/cage/verify.h>

#include "filters.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

namespace sd::cage_internal {
namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using V3 = Eigen::Vector3d;

K::Point_3 kp(const V3& v) { return K::Point_3(v.x(), v.y(), v.z()); }

void pack(const V3& a, const V3& b, const V3& c, double out[9]) {
  for (int k = 0; k < 3; ++k) out[k] = a(k), out[3 + k] = b(k), out[6 + k] = c(k);
}

// q in the closed tetrahedron (a, b, c, d)? Degenerate tetrahedra hold nothing. Certain float
// signs decide first (one face of the tetrahedron with q certainly on its far side: outside;
// all certain and none far: inside); the exact kernel decides the rest.
bool in_tetrahedron(const V3& q, const V3& a, const V3& b, const V3& c, const V3& d) {
  const int of = cage_internal::orient3d_certain(a.data(), b.data(), c.data(), d.data());
  if (of != 0) {
    const int s[4] = {cage_internal::orient3d_certain(q.data(), b.data(), c.data(), d.data()),
                      cage_internal::orient3d_certain(a.data(), q.data(), c.data(), d.data()),
                      cage_internal::orient3d_certain(a.data(), b.data(), q.data(), d.data()),
                      cage_internal::orient3d_certain(a.data(), b.data(), c.data(), q.data())};
    bool certain = true;
    for (int k = 0; k < 4; ++k) {
      if (s[k] == -of) return false;
      certain &= s[k] != 0;
    }
    if (certain) return true;
  }
  const auto o = CGAL::orientation(kp(a), kp(b), kp(c), kp(d));
  if (o == CGAL::COPLANAR) return false;
  const K::Point_3 P = kp(q), A = kp(a), B = kp(b), C = kp(c), D = kp(d);
  return CGAL::orientation(P, B, C, D) != -o && CGAL::orientation(A, P, C, D) != -o && CGAL::orientation(A, B, P, D) != -o &&
         CGAL::orientation(A, B, C, P) != -o;
}

Box box_of(const V3& a, const V3& b, const V3& c) { return {a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c)}; }
}  // namespace

SweepGuard::SweepGuard(const Mesh& input) : index_(input) {
  const Eigen::Index nf = input.F.rows();
  corners_.resize(static_cast<std::size_t>(9 * nf));
  face_boxes_.resize(static_cast<std::size_t>(nf));
  for (Eigen::Index f = 0; f < nf; ++f) {
    const V3 x = input.V.row(input.F(f, 0)), y = input.V.row(input.F(f, 1)), z = input.V.row(input.F(f, 2));
    pack(x, y, z, &corners_[static_cast<std::size_t>(9 * f)]);
    face_boxes_[static_cast<std::size_t>(f)] = box_of(x, y, z);
  }
}

void SweepGuard::prepare(const Box& region) {
  region_ = region;
  cand_.clear();
  index_.faces_near(0.5 * (region.lo + region.hi), 0.5 * (region.hi - region.lo).norm(), cand_);
  prepared_ = true;
}

bool SweepGuard::clear(const V3& old, const V3& p, const std::vector<std::pair<V3, V3>>& ring, bool sides) {
  V3 lo = old.cwiseMin(p), hi = old.cwiseMax(p);
  for (const auto& [b, c] : ring) {
    lo = lo.cwiseMin(b).cwiseMin(c);
    hi = hi.cwiseMax(b).cwiseMax(c);
  }
  const Box all{lo, hi};
  if (!prepared_ || !region_.contains(lo) || !region_.contains(hi)) {
    prepared_ = false;
    cand_.clear();
    index_.faces_near(0.5 * (lo + hi), 0.5 * (hi - lo).norm(), cand_);
  }
  // Boxes of each new face, swept tetrahedron and side triangle, so that the exact tests run only
  // on what can meet (the result is the same; most candidates fail the box test).
  boxes_.clear();
  sweeps_.clear();
  side_boxes_.clear();
  for (const auto& [b, c] : ring) {
    boxes_.push_back(box_of(p, b, c));
    Box s = box_of(old, b, c);
    s.lo = s.lo.cwiseMin(p), s.hi = s.hi.cwiseMax(p);
    sweeps_.push_back(s);
    if (sides) side_boxes_.push_back(box_of(old, p, b));
  }
  double a[9], t[9];
  for (int g : cand_) {
    const Box& bg = face_boxes_[static_cast<std::size_t>(g)];
    if (!all.overlaps(bg)) continue;  // the ball query returns much more than the swept region's box
    const double* cg = &corners_[static_cast<std::size_t>(9) * static_cast<std::size_t>(g)];
    const V3 x(cg[0], cg[1], cg[2]), y(cg[3], cg[4], cg[5]), z(cg[6], cg[7], cg[8]);
    for (std::size_t k = 0; k < ring.size(); ++k) {
      const V3 &b = ring[k].first, &c = ring[k].second;
      if (boxes_[k].overlaps(bg)) {
        pack(p, b, c, a);
        pack(x, y, z, t);
        if (triangles_intersect_exact(a, t)) return false;
      }
      if (sides && side_boxes_[k].overlaps(bg)) {
        pack(old, p, b, a);
        pack(x, y, z, t);
        if (triangles_intersect_exact(a, t)) return false;
      }
      if (!sweeps_[k].overlaps(bg)) continue;
      for (const V3& w : {x, y, z})
        if (sweeps_[k].contains(w) && in_tetrahedron(w, old, p, b, c)) return false;
    }
  }
  return true;
}

}  // namespace sd::cage_internal
