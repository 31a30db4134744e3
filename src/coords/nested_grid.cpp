// The precomputed inverse of a nested-cage map (see NestedInverseGrid in nested.h).
#include <sd/core/coords/rotation.h>
#include <sd/core/error.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <vector>

#include "nested_impl.h"

namespace sd {
namespace {
// A node's or a cell's region of edited space. None: not precomputed (a cell: answer Exact).
// Edge: a cell that a surface of g's pieces crosses (its region is found per lookup).
enum Label : std::uint8_t { None = 0, Out = 1, Shell = 2, In = 3, Vac = 4, Edge = 5 };
constexpr std::uint8_t kLabel = 0x07;
constexpr std::uint8_t kPolish = 0x80;  // a cell's flag: interpolate, then Newton steps
// An Edge cell's flags. Surface A is the edited inner cage; B the outer cage (continuous) or the
// rest inner cage (discrete). Crossed: test the lookup's point; else the cell's side (inside).
// kLocal: the cell lists the triangles crossing it, and kInside* of a crossing surface is the
// cell centre's side, so a point's side follows from the crossings of the segment to the centre.
constexpr std::uint8_t kCrossA = 0x08, kCrossB = 0x10, kInsideA = 0x20, kInsideB = 0x40, kLocal = 0x80;

// Whether the segment p→q crosses triangle (a, b, c): 1 it does, 0 it does not, −1 too close to
// tell (through an edge or a vertex, an end on the triangle, or in its plane).
int segment_crosses(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& a,
                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  constexpr double eps = 1e-9;
  const Eigen::Vector3d dir = q - p, e1 = b - a, e2 = c - a;
  const Eigen::Vector3d pv = dir.cross(e2);
  const double det = e1.dot(pv);
  const double size = dir.norm() * e1.norm() * e2.norm();
  if (std::abs(det) <= 1e-12 * size) {  // parallel: no crossing unless the segment lies in the plane
    const Eigen::Vector3d n = e1.cross(e2);
    return std::abs(n.dot(p - a)) <= eps * n.norm() * (e1.norm() + dir.norm()) ? -1 : 0;
  }
  const double inv = 1 / det;
  const Eigen::Vector3d tv = p - a;
  const double u = tv.dot(pv) * inv;
  if (u < -eps || u > 1 + eps) return 0;
  const Eigen::Vector3d qv = tv.cross(e1);
  const double v = dir.dot(qv) * inv;
  if (v < -eps || u + v > 1 + eps) return 0;
  const double t = e2.dot(qv) * inv;
  if (t < -eps || t > 1 + eps) return 0;
  if (u <= eps || v <= eps || u + v >= 1 - eps || t <= eps || t >= 1 - eps) return -1;
  return 1;
}
}  // namespace

struct NestedInverseGrid::Impl {
  const NestedCageMap::Impl* map = nullptr;  // (the map's heap part: stays put when the map is moved)
  int res = 0, n = 0;                        // cells and nodes along each axis
  double tolerance = 0;                      // (× scale)
  Eigen::Vector3d lo, hi, h;
  std::vector<std::uint8_t> cell;   // Label per cell; None: Exact
  std::vector<std::uint8_t> label;  // Label per node; None: not solved
  std::vector<float> d;             // g(y) − y per node
  std::vector<float> q;             // Rᵀ per node, quaternion (w, x, y, z)
  // Edge cells with kLocal: the triangles crossing them (CSR over `edge_of`; an entry is a face
  // index, with bit 31 set for surface B).
  std::vector<std::uint32_t> edge_of;  // per cell: its row in edge_start, or none
  std::vector<std::uint32_t> edge_start, edge_faces;
  Stats stats;
  static constexpr std::uint32_t kNoRow = 0xffffffffu, kSurfaceB = 0x80000000u;

  // The corners (rows) of surface A's or B's face f.
  void face(bool b, std::uint32_t f, Eigen::Vector3d& p0, Eigen::Vector3d& p1, Eigen::Vector3d& p2) const {
    const Mesh& topo = map->inner->cage();  // (A: the inner cage's faces on the edited vertices)
    const Mesh& outer = map->outer->cage();
    const bool continuous = map->shell != nullptr;
    const Eigen::MatrixX3d& V = !b ? map->inner_seed->cage().V : continuous ? outer.V : topo.V;
    const Eigen::MatrixX3i& F = b && continuous ? outer.F : topo.F;
    p0 = V.row(F(f, 0)), p1 = V.row(F(f, 1)), p2 = V.row(F(f, 2));
  }
  // y's side of surface B (b) or A in Edge cell `ci` from its centre's side `centre_in`: flipped
  // by every crossing of the segment between them; −1 when a crossing is too close to tell.
  int local_side(const Eigen::Vector3d& y, std::size_t ci, const Eigen::Vector3d& centre, bool b,
                 bool centre_in) const {
    const std::uint32_t row = edge_of[ci];
    bool in = centre_in;
    for (std::uint32_t e = edge_start[row]; e < edge_start[row + 1]; ++e) {
      if (((edge_faces[e] & kSurfaceB) != 0) != b) continue;
      Eigen::Vector3d p0, p1, p2;
      face(b, edge_faces[e] & ~kSurfaceB, p0, p1, p2);
      const int x = segment_crosses(centre, y, p0, p1, p2);
      if (x < 0) return -1;
      if (x) in = !in;
    }
    return in ? 1 : 0;
  }
  Eigen::Vector3d cell_centre(const int c[3]) const {
    return lo + (Eigen::Vector3d(c[0], c[1], c[2]).array() + 0.5).matrix().cwiseProduct(h);
  }

  std::size_t node(int i, int j, int k) const { return (static_cast<std::size_t>(k) * n + j) * n + i; }
  std::size_t cell_index(int i, int j, int k) const { return (static_cast<std::size_t>(k) * res + j) * res + i; }
  Eigen::Vector3d node_point(int i, int j, int k) const { return lo + Eigen::Vector3d(i, j, k).cwiseProduct(h); }

  // A lookup in an Edge cell (cell c, position t in it): y's region by the crossing surfaces'
  // point tests; in a moving region, Newton on that region's piece of f, seeded by the cell's
  // corners of that region (each predicting g(y) from its own g and turn).
  Lookup surface(const Eigen::Vector3d& y, std::uint8_t cell, const int c[3], const double t[3]) const {
    const NestedCageMap::Impl& m = *map;
    const bool continuous = m.shell != nullptr;
    Lookup r;
    r.x = y;
    const std::size_t ci = cell_index(c[0], c[1], c[2]);
    const Eigen::Vector3d centre = cell_centre(c);
    auto side = [&](bool b) -> bool {
      const std::uint8_t cross = b ? kCrossB : kCrossA, inside = b ? kInsideB : kInsideA;
      if (!(cell & cross)) return (cell & inside) != 0;
      if (cell & kLocal) {
        const int r = local_side(y, ci, centre, b, (cell & inside) != 0);
        if (r >= 0) return r == 1;
      }
      return (b ? (continuous ? *m.outer : *m.inner) : *m.inner_seed).inside(y);
    };
    Label l = In;
    if (!side(false)) {
      const bool in_b = side(true);
      l = !in_b ? Out : continuous ? Shell : Vac;
    }
    if (l == Out) return r;
    if (l == Vac) {
      r.answer = Answer::Vacated;
      return r;
    }
    Eigen::Vector3d seed = Eigen::Vector3d::Zero();
    double wsum = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const int dx = corner & 1, dy = corner >> 1 & 1, dz = corner >> 2;
      const std::size_t v = node(c[0] + dx, c[1] + dy, c[2] + dz);
      if (label[v] != l) continue;
      const double w = std::max((dx ? t[0] : 1 - t[0]) * (dy ? t[1] : 1 - t[1]) * (dz ? t[2] : 1 - t[2]), 1e-9);
      const Eigen::Vector3d yc = node_point(c[0] + dx, c[1] + dy, c[2] + dz);
      const Eigen::Matrix3d Rt =
          Eigen::Quaterniond(q[4 * v], q[4 * v + 1], q[4 * v + 2], q[4 * v + 3]).toRotationMatrix();
      seed += w * (yc + Eigen::Vector3d(d[3 * v], d[3 * v + 1], d[3 * v + 2]) + Rt * (y - yc));
      wsum += w;
    }
    r.answer = Answer::Exact;
    if (wsum == 0) return r;  // no corner of its region was solved
    r.x = seed / wsum;
    // Newton until a step is at most half the grid's tolerance: the root lies next to the piece's
    // own cage, where the piece's extension has a kink and Newton may converge only linearly
    // (contracting by at most ½, the error left is then below the step), so the step bounds the
    // error by the tolerance the interpolated cells meet (where it converges quadratically, the
    // iterate on the root's side, the error left is far smaller).
    const nested_detail::CagePiece& piece = l == In ? *m.inner : *m.shell;
    const double accept = 0.5 * tolerance * m.scale;
    Eigen::Matrix3d J;
    for (int step = 0; step < 8; ++step) {
      const Eigen::Vector3d res = piece.map(r.x, &J) - y;
      if (!(J.determinant() > 0)) break;
      const Eigen::Vector3d delta = J.partialPivLu().solve(res);
      r.x -= delta;
      if (delta.norm() <= accept) {
        r.answer = Answer::Solved;
        r.Rt = polar_rotation(J).transpose();
        return r;
      }
    }
    r.x = y;
    return r;
  }

  // The constructor's phases, in order (see there).
  static void mark_crossings(Impl& g, const NestedCageMap::Impl& m, bool continuous, std::vector<std::uint8_t>& crossed,
                             std::vector<std::pair<std::uint32_t, std::uint32_t>>& crossings);
  static void label_components(Impl& g, const NestedCageMap::Impl& m, bool continuous,
                               const std::vector<std::uint8_t>& crossed);
  static std::vector<std::uint8_t> wanted_cells(Impl& g, const NestedCageMap::Impl& m, const InverseGridOptions& o,
                                                bool continuous, const std::vector<std::uint8_t>& crossed,
                                                std::vector<std::pair<std::uint32_t, std::uint32_t>>& crossings);
  static void solve_nodes(Impl& g, const NestedCageMap::Impl& m, bool continuous);
  static void choose_interpolation(Impl& g, const NestedCageMap::Impl& m, const InverseGridOptions& o, bool continuous,
                                   const std::vector<std::uint8_t>& wanted);
};

// 1. Cells a surface of g's pieces crosses (conservatively: the triangle's plane meets the cell
// within the triangle's bounds).
void NestedInverseGrid::Impl::mark_crossings(Impl& g, const NestedCageMap::Impl& m, bool continuous,
                                             std::vector<std::uint8_t>& crossed,
                                             std::vector<std::pair<std::uint32_t, std::uint32_t>>& crossings) {
  auto mark = [&](const Mesh& cage, const Eigen::MatrixX3d& V, std::uint8_t bit) {
    const double eps = 1e-9 * m.scale;
    for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
      const Eigen::Vector3d a = V.row(cage.F(f, 0)), b = V.row(cage.F(f, 1)), c = V.row(cage.F(f, 2));
      const Eigen::Vector3d nrm = (b - a).cross(c - a);
      const Eigen::Vector3d tlo = a.cwiseMin(b).cwiseMin(c), thi = a.cwiseMax(b).cwiseMax(c);
      int r0[3], r1[3];
      for (int k = 0; k < 3; ++k) {
        r0[k] = std::clamp(static_cast<int>(std::floor((tlo(k) - eps - g.lo(k)) / g.h(k))), 0, g.res - 1);
        r1[k] = std::clamp(static_cast<int>(std::floor((thi(k) + eps - g.lo(k)) / g.h(k))), 0, g.res - 1);
      }
      const double reach = 0.5 * nrm.cwiseAbs().dot(g.h) + eps * nrm.norm();
      for (int k = r0[2]; k <= r1[2]; ++k)
        for (int j = r0[1]; j <= r1[1]; ++j)
          for (int i = r0[0]; i <= r1[0]; ++i) {
            const Eigen::Vector3d centre = g.lo + (Eigen::Vector3d(i, j, k).array() + 0.5).matrix().cwiseProduct(g.h);
            if (std::abs(nrm.dot(centre - a)) <= reach) {
              const std::size_t c = g.cell_index(i, j, k);
              crossed[c] |= bit;
              crossings.emplace_back(static_cast<std::uint32_t>(c),
                                     static_cast<std::uint32_t>(f) | (bit == kCrossB ? Impl::kSurfaceB : 0u));
            }
          }
    }
  };
  const Mesh& inner_cage = m.inner->cage();
  mark(inner_cage, m.inner_seed->cage().V, kCrossA);  // the edited inner cage
  if (continuous)
    mark(m.outer->cage(), m.outer->cage().V, kCrossB);
  else
    mark(inner_cage, inner_cage.V, kCrossB);  // the vacated space's boundary
}

// 2. The uncrossed cells' connected components, each classified once at a cell centre.
void NestedInverseGrid::Impl::label_components(Impl& g, const NestedCageMap::Impl& m, bool continuous,
                                               const std::vector<std::uint8_t>& crossed) {
  const std::size_t cells = g.cell.size();
  auto classify = [&](const Eigen::Vector3d& y) -> Label {
    if (m.inner_seed->inside(y)) return In;
    if (continuous) return m.outer->inside(y) ? Shell : Out;
    return m.inner->inside(y) ? Vac : Out;
  };
  {
    std::vector<std::size_t> queue;
    for (std::size_t c0 = 0; c0 < cells; ++c0) {
      if (crossed[c0] || g.cell[c0] != None) continue;
      const int i0 = static_cast<int>(c0 % g.res), j0 = static_cast<int>(c0 / g.res % g.res),
                k0 = static_cast<int>(c0 / (std::size_t(g.res) * g.res));
      const Label l = classify(g.lo + (Eigen::Vector3d(i0, j0, k0).array() + 0.5).matrix().cwiseProduct(g.h));
      queue.assign(1, c0);
      g.cell[c0] = l;
      while (!queue.empty()) {
        const std::size_t c = queue.back();
        queue.pop_back();
        const int i = static_cast<int>(c % g.res), j = static_cast<int>(c / g.res % g.res),
                  k = static_cast<int>(c / (std::size_t(g.res) * g.res));
        const int nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k}, {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
        for (const auto& b : nb) {
          if (b[0] < 0 || b[1] < 0 || b[2] < 0 || b[0] >= g.res || b[1] >= g.res || b[2] >= g.res) continue;
          const std::size_t e = g.cell_index(b[0], b[1], b[2]);
          if (crossed[e] || g.cell[e] != None) continue;
          g.cell[e] = l;
          queue.push_back(e);
        }
      }
    }
  }
}

// 3. The cells wanted (the mask, grown by one cell so that their corners' second differences
// have their neighbours), and their corners' regions.
std::vector<std::uint8_t> NestedInverseGrid::Impl::wanted_cells(
    Impl& g, const NestedCageMap::Impl& m, const InverseGridOptions& o, bool continuous,
    const std::vector<std::uint8_t>& crossed, std::vector<std::pair<std::uint32_t, std::uint32_t>>& crossings) {
  const std::size_t cells = g.cell.size(), nodes = g.label.size();
  std::vector<std::uint8_t> wanted(cells, 1);
  if (o.needed) {
    std::vector<std::uint8_t> mask(cells, 0);
    tbb::parallel_for(0, g.res, [&](int k) {
      for (int j = 0; j < g.res; ++j)
        for (int i = 0; i < g.res; ++i) {
          const Eigen::Vector3d a = g.node_point(i, j, k);
          mask[g.cell_index(i, j, k)] = o.needed(a, a + g.h) ? 1 : 0;
        }
    });
    for (int k = 0; k < g.res; ++k)
      for (int j = 0; j < g.res; ++j)
        for (int i = 0; i < g.res; ++i) {
          bool w = false;
          for (int dk = -1; dk <= 1 && !w; ++dk)
            for (int dj = -1; dj <= 1 && !w; ++dj)
              for (int di = -1; di <= 1 && !w; ++di) {
                const int a = i + di, b = j + dj, c = k + dk;
                if (a >= 0 && b >= 0 && c >= 0 && a < g.res && b < g.res && c < g.res)
                  w = mask[g.cell_index(a, b, c)] != 0;
              }
          wanted[g.cell_index(i, j, k)] = w;
        }
  }
  std::vector<std::uint8_t> conflict(nodes, 0);
  for (int k = 0; k < g.res; ++k)
    for (int j = 0; j < g.res; ++j)
      for (int i = 0; i < g.res; ++i) {
        const std::size_t c = g.cell_index(i, j, k);
        if (!wanted[c] || g.cell[c] == None) continue;
        for (int corner = 0; corner < 8; ++corner) {
          const std::size_t v = g.node(i + (corner & 1), j + (corner >> 1 & 1), k + (corner >> 2));
          if (g.label[v] != None && g.label[v] != g.cell[c]) conflict[v] = 1;
          g.label[v] = g.cell[c];
        }
      }
  for (std::size_t v = 0; v < nodes; ++v)
    if (conflict[v]) g.label[v] = None;
  // The wanted cells a surface crosses: their centre's side of each surface, and the triangles
  // crossing them (a point's side then follows from the crossings of its segment to the centre:
  // a few segment tests instead of an evaluation of cage coordinates).
  std::sort(crossings.begin(), crossings.end());
  g.edge_of.assign(cells, Impl::kNoRow);
  g.edge_start.assign(1, 0);
  for (std::size_t e = 0; e < crossings.size();) {
    const std::uint32_t c = crossings[e].first;
    std::size_t e1 = e;
    while (e1 < crossings.size() && crossings[e1].first == c) ++e1;
    if (wanted[c]) {
      g.edge_of[c] = static_cast<std::uint32_t>(g.edge_start.size() - 1);
      for (std::size_t x = e; x < e1; ++x) g.edge_faces.push_back(crossings[x].second);
      g.edge_start.push_back(static_cast<std::uint32_t>(g.edge_faces.size()));
    }
    e = e1;
  }
  tbb::parallel_for(0, g.res, [&](int k) {
    for (int j = 0; j < g.res; ++j)
      for (int i = 0; i < g.res; ++i) {
        const std::size_t c = g.cell_index(i, j, k);
        if (!wanted[c] || !crossed[c]) continue;
        const int ijk[3] = {i, j, k};
        const Eigen::Vector3d centre = g.cell_centre(ijk);
        std::uint8_t e = Edge | crossed[c];
        if (m.inner_seed->inside(centre)) e |= kInsideA;
        if ((continuous ? m.outer : m.inner)->inside(centre)) e |= kInsideB;
        // The local test needs a centre clear of every crossing triangle.
        bool clear = true;
        const std::uint32_t row = g.edge_of[c];
        for (std::uint32_t x = g.edge_start[row]; x < g.edge_start[row + 1] && clear; ++x) {
          Eigen::Vector3d p0, p1, p2;
          g.face((g.edge_faces[x] & Impl::kSurfaceB) != 0, g.edge_faces[x] & ~Impl::kSurfaceB, p0, p1, p2);
          const Eigen::Vector3d n = (p1 - p0).cross(p2 - p0);
          clear = std::abs(n.dot(centre - p0)) > 1e-6 * n.norm() * g.h.norm();
        }
        if (clear) e |= kLocal;
        g.cell[c] = e;
      }
  });
  return wanted;
}

// 4. Newton at the moving nodes, along x lines, each seeded by its predecessor's solution.
void NestedInverseGrid::Impl::solve_nodes(Impl& g, const NestedCageMap::Impl& m, bool continuous) {
  std::atomic<std::size_t> solved{0}, unconverged{0}, evaluations{0};
  std::mutex det_lock;
  double det_min = 1, det_max = 1;
  tbb::parallel_for(tbb::blocked_range<int>(0, g.n * g.n, 8), [&](const tbb::blocked_range<int>& lines) {
    double lmin = 1, lmax = 1;
    std::size_t lsolved = 0, lbad = 0, levals = 0;
    for (int line = lines.begin(); line != lines.end(); ++line) {
      const int j = line % g.n, k = line / g.n;
      int have_prev = 0;  // solved predecessors along the line (of the same piece), up to 2
      Label prev_label = None;
      Eigen::Vector3d prev_x = Eigen::Vector3d::Zero(), prev_y = Eigen::Vector3d::Zero(), prev2_x = prev_x;
      Eigen::Matrix3d prev_J = Eigen::Matrix3d::Identity();
      for (int i = 0; i < g.n; ++i) {
        const std::size_t v = g.node(i, j, k);
        const Label l = static_cast<Label>(g.label[v]);
        if (l != In && !(l == Shell && continuous)) {
          have_prev = 0;
          continue;
        }
        if (prev_label != l) have_prev = 0;
        const nested_detail::CagePiece& piece = l == In ? *m.inner : *m.shell;
        const Eigen::Vector3d y = g.node_point(i, j, k);
        // The seed: from the predecessor's solution and Jacobian (g(y) ≈ x₋₁ + J₋₁⁻¹ (y − y₋₁),
        // error O(h²)), or with two predecessors the midpoint rule g(y) ≈ x₋₂ + 2 J₋₁⁻¹ (y − y₋₁)
        // (error O(h³)); a line's first node from the edited cages' coordinates.
        Eigen::Vector3d seed;
        if (have_prev == 2)
          seed = prev2_x + 2 * prev_J.partialPivLu().solve(y - prev_y);
        else if (have_prev == 1)
          seed = prev_x + prev_J.partialPivLu().solve(y - prev_y);
        else
          seed = (l == In ? *m.inner_seed : *m.shell_seed).map(y, nullptr);
        auto f = [&](const Eigen::Vector3d& x, Eigen::Matrix3d* J) {
          ++levals;
          return piece.map(x, J);
        };
        NestedCageMap::Inverse r;
        bool short_step = false;
        if (have_prev) {
          // Continued from the neighbours, the seed is close: one Newton step whose length is at
          // most 3e-5 × scale leaves an error of ~1e-8 × scale (quadratic convergence), so it is
          // taken without evaluating f again (the Jacobian at the seed serves the neighbours).
          // A longer step is taken too, and Newton goes on from there.
          Eigen::Matrix3d J;
          const Eigen::Vector3d res = f(seed, &J) - y;
          const Eigen::PartialPivLU<Eigen::Matrix3d> lu(J);
          const Eigen::Vector3d step = lu.solve(res);
          if (step.norm() <= 3e-5 * m.scale && J.determinant() > 0) {
            r.x = seed - step, r.J = J, r.converged = true, r.iterations = 1;
            short_step = true;
          } else if (J.determinant() > 0 && step.norm() <= 1e-2 * m.scale) {
            seed -= step;
          }
        }
        if (!short_step)
          r = m.newton(f, y, seed, l == In ? NestedCageMap::Region::Inner : NestedCageMap::Region::Shell, 1e-7);
        ++lsolved;
        const double det = r.J.determinant();
        if (!r.converged || !(det > 0)) {
          ++lbad;
          g.label[v] = None;
          have_prev = 0;
          continue;
        }
        lmin = std::min(lmin, det), lmax = std::max(lmax, det);
        for (int a = 0; a < 3; ++a) g.d[3 * v + a] = static_cast<float>(r.x(a) - y(a));
        const Eigen::Quaterniond rq(Eigen::Matrix3d(polar_rotation(r.J).transpose()));
        g.q[4 * v] = static_cast<float>(rq.w()), g.q[4 * v + 1] = static_cast<float>(rq.x());
        g.q[4 * v + 2] = static_cast<float>(rq.y()), g.q[4 * v + 3] = static_cast<float>(rq.z());
        prev2_x = prev_x, have_prev = std::min(have_prev + 1, 2), prev_label = l, prev_x = r.x, prev_y = y,
        prev_J = r.J;
      }
    }
    solved += lsolved, unconverged += lbad, evaluations += levals;
    const std::lock_guard<std::mutex> guard(det_lock);
    det_min = std::min(det_min, lmin), det_max = std::max(det_max, lmax);
  });
  g.stats.nodes_solved = solved, g.stats.nodes_unconverged = unconverged, g.stats.evaluations = evaluations;
  g.stats.det_min = det_min, g.stats.det_max = det_max;
}

// 5. Which cells interpolate: constant regions always; moving ones where the second
// differences of g at their corners bound trilinear interpolation's error by the tolerance.
void NestedInverseGrid::Impl::choose_interpolation(Impl& g, const NestedCageMap::Impl& m, const InverseGridOptions& o,
                                                   bool continuous, const std::vector<std::uint8_t>& wanted) {
  const double tol = o.tolerance * m.scale;
  std::atomic<std::size_t> needed_cells{0}, interpolated{0}, polished{0}, surface{0};
  std::vector<double> worst(static_cast<std::size_t>(g.res), 0.0);
  tbb::parallel_for(0, g.res, [&](int k) {
    std::size_t lneeded = 0, linterp = 0, lpolish = 0, lsurface = 0;
    for (int j = 0; j < g.res; ++j)
      for (int i = 0; i < g.res; ++i) {
        const std::size_t c = g.cell_index(i, j, k);
        if (!wanted[c]) {
          g.cell[c] = None;
          continue;
        }
        ++lneeded;
        const Label l = static_cast<Label>(g.cell[c] & kLabel);
        if (l == None) continue;
        if (l == Edge) {
          ++lsurface;
          continue;
        }
        bool ok = true;
        for (int corner = 0; corner < 8 && ok; ++corner)
          ok = g.label[g.node(i + (corner & 1), j + (corner >> 1 & 1), k + (corner >> 2))] == l;
        if (ok && (l == In || (l == Shell && continuous))) {
          auto value = [&](int a, int b, int e, Eigen::Vector3d& out) {
            if (a < 0 || b < 0 || e < 0 || a >= g.n || b >= g.n || e >= g.n) return false;
            const std::size_t v = g.node(a, b, e);
            if (g.label[v] != l) return false;
            out = Eigen::Vector3d(g.d[3 * v], g.d[3 * v + 1], g.d[3 * v + 2]);
            return true;
          };
          double err = 0;
          for (int axis = 0; axis < 3 && ok; ++axis) {
            double axis_err = 0;
            for (int edge = 0; edge < 4 && ok; ++edge) {
              // The edge along `axis` through corner offsets (u, w) on the other two axes.
              int p[3] = {i, j, k};
              p[(axis + 1) % 3] += edge & 1, p[(axis + 2) % 3] += edge >> 1;
              auto at = [&](int t, Eigen::Vector3d& out) {
                int q3[3] = {p[0], p[1], p[2]};
                q3[axis] += t;
                return value(q3[0], q3[1], q3[2], out);
              };
              Eigen::Vector3d vm = Eigen::Vector3d::Zero(), v0 = vm, v1 = vm, v2 = vm;
              at(0, v0), at(1, v1);
              double e2 = -1;
              if (at(-1, vm)) e2 = std::max(e2, (vm - 2 * v0 + v1).norm());
              if (at(2, v2)) e2 = std::max(e2, (v0 - 2 * v1 + v2).norm());
              if (e2 < 0) ok = false;
              axis_err = std::max(axis_err, e2);
            }
            err += axis_err / 8;
          }
          if (ok && err > tol) {
            g.cell[c] |= kPolish;  // the region is known and g smooth there: polish the interpolation
            ++lpolish;
            continue;
          }
          if (ok) worst[static_cast<std::size_t>(k)] = std::max(worst[static_cast<std::size_t>(k)], err);
        }
        if (ok)
          ++linterp;
        else
          g.cell[c] = None;
      }
    needed_cells += lneeded, interpolated += linterp, polished += lpolish, surface += lsurface;
  });
  g.stats.cells_needed = needed_cells, g.stats.cells_interpolated = interpolated, g.stats.cells_polished = polished;
  g.stats.cells_surface = surface;
  g.stats.max_error_estimate = *std::max_element(worst.begin(), worst.end()) / m.scale;
}

NestedInverseGrid::NestedInverseGrid(const NestedCageMap& map, const InverseGridOptions& o)
    : impl_(std::make_unique<Impl>()) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& g = *impl_;
  const NestedCageMap::Impl& m = *map.impl_;
  if (o.resolution < 2 || o.resolution > 1024)
    throw InvalidInput(m.o.name + ": the warp grid's resolution must be 2–1024 cells");
  if (!(o.tolerance > 0)) throw InvalidInput(m.o.name + ": the warp grid's tolerance must be positive");
  g.map = map.impl_.get();
  g.res = o.resolution, g.n = o.resolution + 1;
  g.tolerance = o.tolerance;
  g.lo = m.lo, g.hi = m.hi;
  g.h = (g.hi - g.lo) / g.res;
  for (int a = 0; a < 3; ++a)
    if (!(g.h(a) > 0)) throw InvalidInput(m.o.name + ".outer: the outer cage is flat");
  const std::size_t cells = static_cast<std::size_t>(g.res) * g.res * g.res,
                    nodes = static_cast<std::size_t>(g.n) * g.n * g.n;
  g.stats.resolution = g.res, g.stats.cells = cells;
  g.cell.assign(cells, None);
  g.label.assign(nodes, None);
  g.d.assign(3 * nodes, 0.0f);
  g.q.assign(4 * nodes, 0.0f);
  for (std::size_t v = 0; v < nodes; ++v) g.q[4 * v] = 1;
  const bool continuous = m.shell != nullptr;
  if (!map.moves()) {  // nothing moves: every cell is unmoved space
    std::fill(g.cell.begin(), g.cell.end(), static_cast<std::uint8_t>(Out));
    g.stats.cells_needed = g.stats.cells_interpolated = cells;
    g.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return;
  }

  // 1. Cells a surface of g's pieces crosses; 2. the uncrossed cells' connected components,
  // classified; 3. the cells wanted and their corners' regions; 4. Newton at the moving nodes;
  // 5. which cells interpolate.
  std::vector<std::uint8_t> crossed(cells, 0);
  std::vector<std::pair<std::uint32_t, std::uint32_t>> crossings;  // (cell, face | kSurfaceB)
  Impl::mark_crossings(g, m, continuous, crossed, crossings);
  Impl::label_components(g, m, continuous, crossed);
  const std::vector<std::uint8_t> wanted = Impl::wanted_cells(g, m, o, continuous, crossed, crossings);
  Impl::solve_nodes(g, m, continuous);
  Impl::choose_interpolation(g, m, o, continuous, wanted);
  g.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

NestedInverseGrid::~NestedInverseGrid() = default;
NestedInverseGrid::NestedInverseGrid(NestedInverseGrid&&) noexcept = default;
NestedInverseGrid& NestedInverseGrid::operator=(NestedInverseGrid&&) noexcept = default;

const NestedInverseGrid::Stats& NestedInverseGrid::stats() const { return impl_->stats; }

NestedInverseGrid::Lookup NestedInverseGrid::lookup(const Eigen::Vector3d& y) const {
  const Impl& g = *impl_;
  Lookup r;
  r.x = y;
  if (!((y.array() >= g.lo.array()).all() && (y.array() <= g.hi.array()).all())) return r;
  int c[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    const double u = (y(a) - g.lo(a)) / g.h(a);
    c[a] = std::clamp(static_cast<int>(u), 0, g.res - 1);
    t[a] = std::clamp(u - c[a], 0.0, 1.0);
  }
  const std::uint8_t cell = g.cell[g.cell_index(c[0], c[1], c[2])];
  const Label l = static_cast<Label>(cell & kLabel);
  if (l == None) {
    r.answer = Answer::Exact;
    return r;
  }
  if (l == Edge) return g.surface(y, cell, c, t);
  if (l == Out) return r;
  if (l == Vac) {
    r.answer = Answer::Vacated;
    return r;
  }
  // Trilinear: the offset, and the turn (quaternions brought to one hemisphere, blended, normalized).
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  const std::size_t v0 = g.node(c[0], c[1], c[2]);
  const Eigen::Vector4d q0(g.q[4 * v0], g.q[4 * v0 + 1], g.q[4 * v0 + 2], g.q[4 * v0 + 3]);
  bool same_turn = true;
  for (int corner = 0; corner < 8; ++corner) {
    const int dx = corner & 1, dy = corner >> 1 & 1, dz = corner >> 2;
    const double w = (dx ? t[0] : 1 - t[0]) * (dy ? t[1] : 1 - t[1]) * (dz ? t[2] : 1 - t[2]);
    const std::size_t v = g.node(c[0] + dx, c[1] + dy, c[2] + dz);
    d += w * Eigen::Vector3d(g.d[3 * v], g.d[3 * v + 1], g.d[3 * v + 2]);
    Eigen::Vector4d qc(g.q[4 * v], g.q[4 * v + 1], g.q[4 * v + 2], g.q[4 * v + 3]);
    same_turn = same_turn && qc == q0;
    if (qc.dot(q0) < 0) qc = -qc;
    q += w * qc;
  }
  if (same_turn) q = q0;
  r.answer = Answer::Moved;
  r.x = y + d;
  r.Rt = Eigen::Quaterniond(q(0), q(1), q(2), q(3)).normalized().toRotationMatrix();
  if (cell & kPolish) {
    // Newton on the cell's piece of f from the interpolated point, until a step is short enough
    // or after four; the turn from the last Jacobian. g is smooth in the cell, so Newton
    // converges quadratically: a step s leaves an error of about C s², and a step of
    // 0.03 √tolerance × scale (3e-4 at the default) leaves 1e-3·C·scale·tolerance, a few per cent
    // of the tolerance for the C·scale ≈ 30 that the bench's worst case shows.
    const NestedCageMap::Impl& m = *g.map;
    const nested_detail::CagePiece& piece = l == In ? *m.inner : *m.shell;
    const double polish_accept = 0.03 * std::sqrt(g.tolerance) * m.scale;
    Eigen::Matrix3d J;
    for (int step = 0; step < 4; ++step) {
      const Eigen::Vector3d dx = piece.map(r.x, &J) - y;
      const Eigen::Vector3d delta = J.partialPivLu().solve(dx);
      r.x -= delta;
      if (delta.norm() <= polish_accept) break;
    }
    r.Rt = polar_rotation(J).transpose();
    r.answer = Answer::Polished;
  }
  return r;
}

}  // namespace sd
