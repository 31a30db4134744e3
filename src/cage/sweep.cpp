#include "sweep.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <sd/core/cage/verify.h>

#include <algorithm>
#include <cmath>

#include "filters.h"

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
  return CGAL::orientation(P, B, C, D) != -o && CGAL::orientation(A, P, C, D) != -o &&
         CGAL::orientation(A, B, P, D) != -o && CGAL::orientation(A, B, C, P) != -o;
}

Box box_of(const V3& a, const V3& b, const V3& c) { return {a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c)}; }
}  // namespace

SweepGuard::SweepGuard(const Mesh& input) : index_(input) {
  const Eigen::Index nf = input.F.rows();
  corners_.resize(static_cast<std::size_t>(9 * nf));
  face_boxes_.resize(static_cast<std::size_t>(nf));
  V3 lo = V3::Constant(INFINITY), hi = -lo;
  double extent = 0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const V3 x = input.V.row(input.F(f, 0)), y = input.V.row(input.F(f, 1)), z = input.V.row(input.F(f, 2));
    pack(x, y, z, &corners_[static_cast<std::size_t>(9 * f)]);
    const Box b = box_of(x, y, z);
    face_boxes_[static_cast<std::size_t>(f)] = b;
    lo = lo.cwiseMin(b.lo), hi = hi.cwiseMax(b.hi);
    extent += (b.hi - b.lo).maxCoeff();
  }
  // Cells of about four mean face sizes (a face meets one or two), at most 256 per axis and about
  // two per face in all; a face spanning more than 64 cells is kept aside (big_) and always
  // taken, so that a few large faces among many small ones cannot fill the grid.
  const V3 span = (hi - lo).cwiseMax(1e-12);
  cell_ = std::max({4 * extent / static_cast<double>(std::max<Eigen::Index>(nf, 1)), span.maxCoeff() / 256, 1e-12});
  const double most = std::max(4096.0, 2.0 * static_cast<double>(nf));
  auto count = [&](double c) {
    double n = 1;
    for (int k = 0; k < 3; ++k) n *= std::max(1.0, std::ceil(span(k) / c));
    return n;
  };
  while (count(cell_) > most) cell_ *= 1.25;
  lo_ = lo;
  for (int k = 0; k < 3; ++k) dims_[k] = std::clamp(static_cast<int>(std::ceil(span(k) / cell_)), 1, 256);
  const std::size_t cells = static_cast<std::size_t>(dims_[0]) * dims_[1] * dims_[2];
  cell_start_.assign(cells + 1, 0);
  auto range = [&](const Box& b, int a[3], int z[3]) {
    for (int k = 0; k < 3; ++k) {
      a[k] = std::clamp(static_cast<int>(std::floor((b.lo(k) - lo_(k)) / cell_)), 0, dims_[k] - 1);
      z[k] = std::clamp(static_cast<int>(std::floor((b.hi(k) - lo_(k)) / cell_)), 0, dims_[k] - 1);
    }
  };
  for (int pass = 0; pass < 2; ++pass) {
    for (Eigen::Index f = 0; f < nf; ++f) {
      int a[3], z[3];
      range(face_boxes_[static_cast<std::size_t>(f)], a, z);
      if ((z[0] - a[0] + 1) * (z[1] - a[1] + 1) * (z[2] - a[2] + 1) > 64) {
        if (pass == 0) big_.push_back(static_cast<int>(f));
        continue;
      }
      for (int k = a[2]; k <= z[2]; ++k)
        for (int j = a[1]; j <= z[1]; ++j)
          for (int i = a[0]; i <= z[0]; ++i) {
            const std::size_t c = (static_cast<std::size_t>(k) * dims_[1] + j) * dims_[0] + i;
            if (pass == 0)
              ++cell_start_[c + 1];
            else
              cell_faces_[static_cast<std::size_t>(cell_start_[c]++)] = static_cast<int>(f);
          }
    }
    if (pass == 0) {
      for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
      cell_faces_.resize(static_cast<std::size_t>(cell_start_[cells]));
    } else {
      // The second pass advanced every start to the next cell's: shift back.
      for (std::size_t c = cells; c > 0; --c) cell_start_[c] = cell_start_[c - 1];
      cell_start_[0] = 0;
    }
  }
  seen_.assign(static_cast<std::size_t>(nf), 0u);
  owned_.assign(static_cast<std::size_t>(nf), 0);
  std::vector<char> taken(static_cast<std::size_t>(input.V.rows()), 0);
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      char& t = taken[static_cast<std::size_t>(input.F(f, k))];
      if (!t) t = 1, owned_[static_cast<std::size_t>(f)] |= static_cast<unsigned char>(1u << k);
    }
}

void SweepGuard::faces_in(const Box& box) {
  cand_.clear();
  if (++query_ == 0) {
    std::fill(seen_.begin(), seen_.end(), 0u);
    query_ = 1;
  }
  for (int f : big_) {
    seen_[static_cast<std::size_t>(f)] = query_;
    if (box.overlaps(face_boxes_[static_cast<std::size_t>(f)])) cand_.push_back(f);
  }
  int a[3], z[3];
  for (int k = 0; k < 3; ++k) {
    if (box.hi(k) < lo_(k) || box.lo(k) > lo_(k) + cell_ * dims_[k]) return;
    a[k] = std::clamp(static_cast<int>(std::floor((box.lo(k) - lo_(k)) / cell_)), 0, dims_[k] - 1);
    z[k] = std::clamp(static_cast<int>(std::floor((box.hi(k) - lo_(k)) / cell_)), 0, dims_[k] - 1);
  }
  for (int k = a[2]; k <= z[2]; ++k)
    for (int j = a[1]; j <= z[1]; ++j)
      for (int i = a[0]; i <= z[0]; ++i) {
        const std::size_t c = (static_cast<std::size_t>(k) * dims_[1] + j) * dims_[0] + i;
        for (int q = cell_start_[c]; q < cell_start_[c + 1]; ++q) {
          const int f = cell_faces_[static_cast<std::size_t>(q)];
          if (seen_[static_cast<std::size_t>(f)] == query_) continue;
          seen_[static_cast<std::size_t>(f)] = query_;
          if (box.overlaps(face_boxes_[static_cast<std::size_t>(f)])) cand_.push_back(f);
        }
      }
}

void SweepGuard::prepare(const Box& region) {
  region_ = region;
  faces_in(region);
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
    faces_in(all);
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
    if (!all.overlaps(bg)) continue;  // the prepared region is larger than one trial's swept box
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
      // Each input vertex is tested through one face only (the first that has it): a vertex in a
      // swept box lies in that face's box too, so that face is a candidate whenever it matters.
      const unsigned own = owned_[static_cast<std::size_t>(g)];
      if (own == 0 || !sweeps_[k].overlaps(bg)) continue;
      const V3* corner[3] = {&x, &y, &z};
      for (int q = 0; q < 3; ++q)
        if ((own >> q & 1u) && sweeps_[k].contains(*corner[q]) && in_tetrahedron(*corner[q], old, p, b, c))
          return false;
    }
  }
  return true;
}

}  // namespace sd::cage_internal
