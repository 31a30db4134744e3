// Enveloping QEM simplification ([seed-cage] §3.1, Algorithm 1) on OpenMesh's half-edge
// structure. Per edge (FindVe): solve the QP for v_e over the edge umbrella's half-spaces,
// error E = x̄ᵀQx̄, priority S_c·S_n·E; a heap with lazy invalidation (a version per edge);
// after a collapse every edge whose umbrella or Laplacians changed (the 2-ring) is re-evaluated.
// The last collapses (CageOptions::reach_tail, not in the paper) are ordered by reach instead:
// how far the new umbrella would lie from the input.
#include <sd/core/cage/push_out.h>
#include <sd/core/cage/qp3.h>
#include <sd/core/cage/simplify.h>
#include <sd/core/cage/verify.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/mesh/winding.h>

#include <Eigen/Geometry>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <queue>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace sd {
namespace {

struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::PrevHalfedge);
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

Eigen::Vector3d ev(const OMesh::Point& p) { return {p[0], p[1], p[2]}; }

struct Candidate {
  double priority;
  double length;  // tie-break: shorter edges first
  int edge;
  unsigned version;
  bool operator>(const Candidate& o) const {
    return priority != o.priority ? priority > o.priority : length != o.length ? length > o.length : edge > o.edge;
  }
};

// Uniform grid over the bounding box holding the cage faces by their bounding boxes, updated as
// faces move: finds the cage faces a new umbrella could hit without testing them all.
class FaceGrid {
 public:
  void init(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, std::size_t faces) {
    lo_ = lo;
    const Eigen::Vector3d ext = (hi - lo).cwiseMax(1e-12);
    cell_ = ext / kN;
    cells_.assign(kN * kN * kN, {});
    where_.assign(faces, {});
  }
  void insert(int f, const Eigen::Vector3d& blo, const Eigen::Vector3d& bhi) {
    visit(blo, bhi, [&](int c) {
      cells_[c].push_back(f);
      where_[f].push_back(c);
    });
  }
  void remove(int f) {
    for (int c : where_[f]) {
      auto& v = cells_[c];
      v.erase(std::find(v.begin(), v.end(), f));
    }
    where_[f].clear();
  }
  /// Calls fn(face) for every face in the cells meeting the box (a face in several cells comes
  /// once per cell).
  template <class Fn>
  void visit_faces(const Eigen::Vector3d& blo, const Eigen::Vector3d& bhi, Fn&& fn) const {
    visit(blo, bhi, [&](int c) {
      for (int f : cells_[c]) fn(f);
    });
  }

 private:
  static constexpr int kN = 64;
  template <class Fn>
  void visit(const Eigen::Vector3d& blo, const Eigen::Vector3d& bhi, Fn&& fn) const {
    int a[3], b[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = std::clamp(static_cast<int>(std::floor((blo(k) - lo_(k)) / cell_(k))), 0, kN - 1);
      b[k] = std::clamp(static_cast<int>(std::floor((bhi(k) - lo_(k)) / cell_(k))), 0, kN - 1);
    }
    for (int z = a[2]; z <= b[2]; ++z)
      for (int y = a[1]; y <= b[1]; ++y)
        for (int x = a[0]; x <= b[0]; ++x) fn((z * kN + y) * kN + x);
  }
  Eigen::Vector3d lo_, cell_;
  std::vector<std::vector<int>> cells_;
  std::vector<std::vector<int>> where_;
};

class Simplifier {
 public:
  Simplifier(const Mesh& input, const CageOptions& o) : in_(input), o_(o) {
    for (Eigen::Index i = 0; i < input.V.rows(); ++i)
      m_.add_vertex(OMesh::Point(input.V(i, 0), input.V(i, 1), input.V(i, 2)));
    for (Eigen::Index f = 0; f < input.F.rows(); ++f) {
      const auto fh = m_.add_face(m_.vertex_handle(input.F(f, 0)), m_.vertex_handle(input.F(f, 1)),
                                  m_.vertex_handle(input.F(f, 2)));
      if (!fh.is_valid())
        throw InvalidInput("simplify_envelope: face " + std::to_string(f) + " makes the mesh non-manifold");
    }
    Eigen::Vector3d lo, hi;
    bounding_box(input, lo, hi);
    diag_ = (hi - lo).norm();
    // Vertex quadrics: area-weighted sums of the incident face planes.
    Q_.assign(m_.n_vertices(), Eigen::Matrix4d::Zero());
    for (auto fh : m_.faces()) {
      Eigen::Vector3d n;
      double area;
      Eigen::Vector3d p0;
      face_plane(fh, n, area, p0);
      if (area <= 0) continue;
      const Eigen::Vector4d pl(n.x(), n.y(), n.z(), -n.dot(p0));
      const Eigen::Matrix4d K = area * pl * pl.transpose();
      for (auto vh : m_.fv_range(fh)) Q_[vh.idx()] += K;
    }
    // Regularizer scale: typical quadric magnitude (area of an average face).
    double total_area = 0;
    for (auto fh : m_.faces()) {
      Eigen::Vector3d n, p0;
      double a;
      face_plane(fh, n, a, p0);
      total_area += a;
    }
    lambda_ = o_.regularizer * std::max(total_area / std::max<std::size_t>(1, m_.n_faces()), 1e-30);
    version_.assign(m_.n_edges(), 0);
    dirty_.assign(m_.n_edges(), 0);
    queued_.assign(m_.n_edges(), 0);
    target_.assign(m_.n_edges(), Eigen::Vector3d::Zero());
    fallback_.assign(m_.n_edges(), 0);
    error_.assign(m_.n_edges(), 0.0);
    // The grid spans a box larger than the input: cage vertices move outward.
    grid_.init(lo - Eigen::Vector3d::Constant(0.25 * diag_), hi + Eigen::Vector3d::Constant(0.25 * diag_),
               m_.n_faces());
    fid_.assign(3 * m_.n_faces(), -1);
    fpos_.assign(9 * m_.n_faces(), 0.0);
    flo_.assign(m_.n_faces(), Eigen::Vector3d::Zero());
    fhi_.assign(m_.n_faces(), Eigen::Vector3d::Zero());
    mark_.assign(m_.n_faces(), 0u);
    fnormal_.assign(m_.n_faces(), Eigen::Vector3d::Zero());
    foffset_.assign(m_.n_faces(), 0.0);
    for (auto fh : m_.faces()) grid_insert(fh);
  }

  Mesh run(CageStats& st) {
    const auto t0 = std::chrono::steady_clock::now();
    st.input_vertices = m_.n_vertices();
    std::size_t alive = m_.n_vertices();
    const std::size_t target = static_cast<std::size_t>(std::max(4, o_.target_vertices));
    const std::size_t planned = alive > target ? alive - target : 0;
    st.stop_reason = alive <= target ? "target reached" : "no valid collapse left";
    const double tol = o_.tolerance * diag_ * diag_;
    // The tail: from reach_tail × the target on, collapses are ordered by their reach (from the
    // start when the input is already that small: one evaluation of every edge, not two).
    const double tail = o_.reach_tail < 0 ? 2.0 : o_.reach_tail;
    const double tail_at = o_.enveloping && tail > 0 ? tail * static_cast<double>(target) : 0;
    if (alive > target && static_cast<double>(alive) <= tail_at)
      start_tail(alive, st);
    else
      for (auto eh : m_.edges()) find_ve(eh.idx(), st);
    while (alive > target) {
      if (!index_ && static_cast<double>(alive) <= tail_at) start_tail(alive, st);
      if (heap_.empty()) {
        st.stop_reason = "no valid collapse left";
        break;
      }
      const Candidate c = heap_.top();
      heap_.pop();
      const auto eh = m_.edge_handle(c.edge);
      if (m_.status(eh).deleted() || c.version != version_[c.edge]) continue;
      if (dirty_[c.edge]) {
        // Its umbrella changed since it was queued (lazy update): re-evaluate and re-queue.
        dirty_[c.edge] = 0;
        find_ve(c.edge, st);
        continue;
      }
      if (!std::isfinite(c.priority)) {
        st.stop_reason = "no valid collapse left (remaining edges have singular umbrellas)";
        break;
      }
      if (error_[c.edge] > tol) {
        st.stop_reason = "tolerance reached";
        break;
      }
      const bool fallback = fallback_[c.edge];
      if (!collapse(c.edge, st)) continue;
      --alive;
      ++st.collapses;
      st.reach_ordered += index_ != nullptr;
      st.fallback_collapses += fallback;
      if (o_.progress && (st.collapses % 64 == 0 || alive == target)) o_.progress(st.collapses, planned);
      if (o_.debug_check_enclosure) check_enclosure();
    }
    if (alive == target) st.stop_reason = "target reached";
    m_.garbage_collection();
    Mesh out = to_mesh();
    if (o_.push_out && o_.enveloping) st.stuck_faces = push_out(out);
    st.output_vertices = static_cast<std::size_t>(out.V.rows());
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }

 private:
  void face_plane(OMesh::FaceHandle fh, Eigen::Vector3d& n, double& area, Eigen::Vector3d& p0) const {
    auto it = m_.cfv_iter(fh);
    p0 = ev(m_.point(*it));
    const Eigen::Vector3d p1 = ev(m_.point(*++it)), p2 = ev(m_.point(*++it));
    plane_of(p0, p1, p2, n, area);
  }
  // Unit normal (unnormalised when degenerate) and area of the triangle p0 p1 p2.
  static void plane_of(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                       Eigen::Vector3d& n, double& area) {
    n = (p1 - p0).cross(p2 - p0);
    area = 0.5 * n.norm();
    if (area > 0) n /= 2 * area;
  }

  // Inserts a face into the grid and caches its vertex ids, coordinates and box (every face whose
  // vertices or corners change is re-inserted, so the cache stays current).
  void grid_insert(OMesh::FaceHandle fh) {
    const int f = fh.idx();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
    Eigen::Vector3d p[3];
    int k = 0;
    for (auto v : m_.fv_range(fh)) {
      p[k] = ev(m_.point(v));
      fid_[3 * f + k] = v.idx();
      for (int c = 0; c < 3; ++c) fpos_[9 * f + 3 * k + c] = p[k](c);
      lo = lo.cwiseMin(p[k]);
      hi = hi.cwiseMax(p[k]);
      ++k;
    }
    flo_[f] = lo;
    fhi_[f] = hi;
    Eigen::Vector3d n;
    double area;
    plane_of(p[0], p[1], p[2], n, area);  // the corners in face_plane's order
    fnormal_[f] = n;
    foffset_[f] = n.dot(p[0]);
    grid_.insert(f, lo, hi);
  }

  // Would the umbrella of x (collapsing h) make the cage intersect itself? Each new face is
  // tested against the cage faces near it (grid) and against the other new faces, with exact
  // predicates: faces sharing no vertex must not meet, faces sharing one vertex must not meet
  // elsewhere, faces sharing an edge must not fold onto each other. Faces of the old umbrella
  // (being replaced) are skipped.
  bool hits_cage(OMesh::HalfedgeHandle h, const Eigen::Vector3d& x) {
    const auto a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    // Faces of the old umbrella are skipped: marked with this call's stamp.
    if (++stamp_ == 0) {
      std::fill(mark_.begin(), mark_.end(), 0u);
      stamp_ = 1;
    }
    const unsigned old_mark = stamp_;
    for (auto v : {a, b})
      for (auto fh : m_.vf_range(v)) mark_[fh.idx()] = old_mark;
    const auto f0 = m_.face_handle(h), f1 = m_.face_handle(m_.opposite_halfedge_handle(h));
    std::vector<Tri>& fresh = fresh_buf_;
    fresh.clear();
    Eigen::Vector3d ulo = Eigen::Vector3d::Constant(INFINITY), uhi = -ulo;
    for (auto v : {a, b})
      for (auto fh : m_.vf_range(v)) {
        if (fh == f0 || fh == f1) continue;
        Tri t;
        t.lo = Eigen::Vector3d::Constant(INFINITY);
        t.hi = -t.lo;
        const int* id = &fid_[3 * fh.idx()];
        const double* q = &fpos_[9 * fh.idx()];
        for (int k = 0; k < 3; ++k) {
          const bool moved = id[k] == a.idx() || id[k] == b.idx();
          const Eigen::Vector3d p = moved ? x : Eigen::Vector3d(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
          t.v[k] = moved ? -1 : id[k];
          for (int c = 0; c < 3; ++c) t.p[3 * k + c] = p(c);
          t.lo = t.lo.cwiseMin(p);
          t.hi = t.hi.cwiseMax(p);
        }
        ulo = ulo.cwiseMin(t.lo);
        uhi = uhi.cwiseMax(t.hi);
        fresh.push_back(t);
      }
    // New faces among themselves.
    for (std::size_t i = 0; i < fresh.size(); ++i)
      for (std::size_t j = i + 1; j < fresh.size(); ++j)
        if (faces_conflict(fresh[i].v, fresh[i].p, fresh[j].v, fresh[j].p)) return true;
    // New faces against the rest of the cage: the faces in the grid cells of the umbrella's box,
    // each once (a second stamp), box-filtered per new face before the exact test.
    const unsigned seen_mark = ++stamp_;
    bool hit = false;
    grid_.visit_faces(ulo, uhi, [&](int g) {
      if (hit || mark_[g] == old_mark || mark_[g] == seen_mark) return;
      mark_[g] = seen_mark;
      const Eigen::Vector3d& glo = flo_[g];
      const Eigen::Vector3d& ghi = fhi_[g];
      if ((glo.array() > uhi.array()).any() || (ghi.array() < ulo.array()).any()) return;
      for (const Tri& t : fresh) {
        if ((glo.array() > t.hi.array()).any() || (ghi.array() < t.lo.array()).any()) continue;
        if (faces_conflict(t.v, t.p, &fid_[3 * g], &fpos_[9 * g])) {
          hit = true;
          return;
        }
      }
    });
    return hit;
  }

  Eigen::Vector3d laplacian(OMesh::VertexHandle vh) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int k = 0;
    for (auto w : m_.vv_range(vh)) {
      sum += ev(m_.point(w));
      ++k;
    }
    return k ? Eigen::Vector3d(ev(m_.point(vh)) - sum / k) : Eigen::Vector3d::Zero();
  }

  // Faces of the new umbrella VU(x) after collapsing (a, b) into x: each face around a or b
  // except the two on the edge, with a and b replaced by x. Returns false if a face would flip
  // or degenerate. Fills S_n.
  bool new_umbrella(OMesh::HalfedgeHandle h, const Eigen::Vector3d& x, double& sn) const {
    const auto a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const auto f0 = m_.face_handle(h), f1 = m_.face_handle(m_.opposite_halfedge_handle(h));
    // Other vertex → (normal of the first new face through it); few entries, a flat list.
    std::vector<std::pair<int, Eigen::Vector3d>>& spoke = spoke_buf_;
    spoke.clear();
    sn = 0;
    const double min_area = 1e-14 * diag_ * diag_;
    for (auto v : {a, b})
      for (auto fh : m_.vf_range(v)) {
        if (fh == f0 || fh == f1) continue;
        Eigen::Vector3d p[3], old[3];
        int others[2], no = 0;
        const int* id = &fid_[3 * fh.idx()];
        const double* q = &fpos_[9 * fh.idx()];
        for (int k = 0; k < 3; ++k) {
          old[k] = Eigen::Vector3d(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
          const bool moved = id[k] == a.idx() || id[k] == b.idx();
          p[k] = moved ? x : old[k];
          if (!moved) others[no++] = id[k];
        }
        const Eigen::Vector3d n_new = (p[1] - p[0]).cross(p[2] - p[0]);
        const Eigen::Vector3d n_old = (old[1] - old[0]).cross(old[2] - old[0]);
        if (0.5 * n_new.norm() <= min_area || n_new.dot(n_old) <= 0) return false;
        const Eigen::Vector3d nu = n_new.normalized();
        for (int j = 0; j < no; ++j) {
          auto it = std::find_if(spoke.begin(), spoke.end(), [&](const auto& sp) { return sp.first == others[j]; });
          if (it == spoke.end()) {
            spoke.emplace_back(others[j], nu);
          } else {
            const double s = (it->second + nu).squaredNorm();
            sn += 1.0 / std::max(s, 1e-12);
          }
        }
      }
    return true;
  }

  // Is x farther from the old umbrella (its nearest face) than `factor` times the umbrella's
  // radius (the farthest of its vertices from the edge midpoint)? `off` gets that distance over
  // the radius when it has to be measured. The umbrella holds the midpoint, so x within factor ×
  // radius of it is near without measuring (the common case).
  bool far_from_umbrella(const std::vector<OMesh::FaceHandle>& faces, const Eigen::Vector3d& mid,
                         const Eigen::Vector3d& x, double factor, double& off) const {
    double r2 = 0;
    for (auto fh : faces) {
      const double* q = &fpos_[9 * fh.idx()];
      for (int k = 0; k < 3; ++k)
        r2 = std::max(r2, (Eigen::Vector3d(q[3 * k], q[3 * k + 1], q[3 * k + 2]) - mid).squaredNorm());
    }
    off = 0;
    if (!(r2 > 0) || (x - mid).squaredNorm() <= factor * factor * r2) return false;
    double d2 = INFINITY;
    for (auto fh : faces) {
      const double* q = &fpos_[9 * fh.idx()];
      d2 = std::min(d2,
                    point_triangle_distance_sq(x, Eigen::Vector3d(q[0], q[1], q[2]), Eigen::Vector3d(q[3], q[4], q[5]),
                                               Eigen::Vector3d(q[6], q[7], q[8])));
    }
    off = std::sqrt(d2 / r2);
    return off > factor;
  }

  // Switches the order to reach (CageOptions::reach_tail): every edge is evaluated again.
  void start_tail(std::size_t alive, CageStats& st) {
    index_ = std::make_unique<MeshIndex>(in_);
    st.reach_tail_from = alive;
    heap_ = {};
    for (auto eh : m_.edges()) {
      dirty_[eh.idx()] = 0;
      find_ve(eh.idx(), st);
    }
  }

  // How far the umbrella that x would make (collapsing h) reaches from the input, sampled: the
  // distance to the input of x and, per new face, of its centroid and of the midpoint of the
  // spoke leaving x (each spoke once around the umbrella) — where a face spanning a concavity
  // is farthest from it. The QEM error measures the new vertex against the input's planes
  // (summed, area-weighted); this is the farthest place of the new faces themselves.
  double reach(OMesh::HalfedgeHandle h, const Eigen::Vector3d& x) const {
    const auto a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const auto f0 = m_.face_handle(h), f1 = m_.face_handle(m_.opposite_halfedge_handle(h));
    double worst = index_->closest_point(x).distance;
    for (auto v : {a, b})
      for (auto fh : m_.vf_range(v)) {
        if (fh == f0 || fh == f1) continue;
        const int* id = &fid_[3 * fh.idx()];
        const double* q = &fpos_[9 * fh.idx()];
        Eigen::Vector3d p[3];
        int at = 0;  // the corner that becomes x
        for (int k = 0; k < 3; ++k) {
          const bool moved = id[k] == a.idx() || id[k] == b.idx();
          p[k] = moved ? x : Eigen::Vector3d(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
          if (moved) at = k;
        }
        worst = std::max(worst, index_->closest_point((p[0] + p[1] + p[2]) / 3).distance);
        worst = std::max(worst, index_->closest_point(0.5 * (p[at] + p[(at + 1) % 3])).distance);
      }
    return worst;
  }

  void find_ve(int e, CageStats& st) {
    ++version_[e];
    const auto eh = m_.edge_handle(e);
    const auto h = m_.halfedge_handle(eh, 0);
    const auto a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const Eigen::Vector3d pa = ev(m_.point(a)), pb = ev(m_.point(b));
    // Edge umbrella constraints n_f·x ≥ n_f·p_f.
    std::vector<OMesh::FaceHandle>& faces = faces_buf_;
    faces.clear();
    for (auto fh : m_.vf_range(a)) faces.push_back(fh);
    const int ia = a.idx();
    for (auto fh : m_.vf_range(b)) {
      const int* id = &fid_[3 * fh.idx()];
      if (id[0] != ia && id[1] != ia && id[2] != ia) faces.push_back(fh);
    }
    // Row buffers reused across calls (no allocation per edge); the QP takes a view of them.
    if (A_buf_.rows() < static_cast<Eigen::Index>(faces.size())) {
      A_buf_.resize(static_cast<Eigen::Index>(2 * faces.size() + 16), 3);
      b_buf_.resize(A_buf_.rows());
    }
    auto A = A_buf_.topRows(static_cast<Eigen::Index>(faces.size()));
    auto bb = b_buf_.head(static_cast<Eigen::Index>(faces.size()));
    Eigen::Vector3d nsum = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < faces.size(); ++k) {
      const int f = faces[k].idx();
      A.row(static_cast<Eigen::Index>(k)) = fnormal_[f].transpose();
      bb(static_cast<Eigen::Index>(k)) = foffset_[f];
      nsum += fnormal_[f];
    }
    const Eigen::Matrix4d Q = Q_[a.idx()] + Q_[b.idx()];
    const Eigen::Vector3d mid = 0.5 * (pa + pb);
    Eigen::Matrix3d H;
    Eigen::Vector3d g;
    if (o_.placement == Placement::Qem) {
      H = 2.0 * (Q.topLeftCorner<3, 3>() + lambda_ * Eigen::Matrix3d::Identity());
      g = 2.0 * (Q.topRightCorner<3, 1>() - lambda_ * mid);
    } else {
      // Σ_f D(x, f) = (Σ n_f)·x + const; the regularizer keeps it bounded on flat umbrellas.
      const double mu = o_.regularizer * 1e3 / std::max(diag_, 1e-30);
      H = 2.0 * mu * Eigen::Matrix3d::Identity();
      g = nsum - 2.0 * mu * mid;
    }
    const Eigen::Index rows = o_.enveloping ? A.rows() : 0;  // the baseline has no constraints
    Qp3Result r = solve_qp3(H, g, A.topRows(rows), bb.head(rows), 1e-12 * (1 + diag_));
    double priority = std::numeric_limits<double>::infinity();
    double error = std::numeric_limits<double>::infinity();
    double far = 0;  // > 0: a far placement, replaced; how far the replacement is (× radius)
    double off = 0;
    if (r.feasible && o_.enveloping && o_.far_placement > 0 &&
        far_from_umbrella(faces, mid, r.x, o_.far_placement, off)) {
      ++st.far_placements;
      const Qp3Result near = solve_qp3(2.0 * Eigen::Matrix3d::Identity(), -2.0 * mid, A, bb, 1e-12 * (1 + diag_));
      if (near.feasible) {
        r = near;
        far_from_umbrella(faces, mid, r.x, 0.0, off);
      }
      far = 1 + std::min(off, 1e6);  // keeps kFallback · far finite
    }
    if (r.feasible) {
      const Eigen::Vector4d xb(r.x.x(), r.x.y(), r.x.z(), 1.0);
      error = std::max(0.0, xb.dot(Q * xb));
      if (index_) {
        priority = reach(h, r.x);
        // S_n, relative to a flat umbrella's (¼ per spoke), still keeps folds away.
        double sn;
        if (o_.use_sn && new_umbrella(h, r.x, sn) && !spoke_buf_.empty())
          priority *= std::max(1.0, sn / (0.25 * static_cast<double>(spoke_buf_.size())));
      } else {
        priority = error;
        if (o_.use_sc) priority *= laplacian(a).norm() * (r.x - pa).norm() + laplacian(b).norm() * (r.x - pb).norm();
        if (o_.use_sn) {
          double sn;
          if (new_umbrella(h, r.x, sn)) priority *= sn;
        }
      }
      // After every ordinary candidate (finite, above any real priority), nearest first.
      if (far > 0) priority = kFallback * far;
    } else {
      ++st.singular_edges;
    }
    target_[e] = r.x;
    fallback_[e] = far > 0;
    error_[e] = error;
    heap_.push({priority, (pa - pb).norm(), e, version_[e]});
    queued_[e] = 1;
  }

  bool collapse(int e, CageStats& st) {
    const auto eh = m_.edge_handle(e);
    OMesh::HalfedgeHandle h = m_.halfedge_handle(eh, 0);
    if (!m_.is_collapse_ok(h)) {
      h = m_.halfedge_handle(eh, 1);
      if (!m_.is_collapse_ok(h)) {
        ++st.rejected_link;
        return false;
      }
    }
    double sn;
    if (!new_umbrella(h, target_[e], sn)) {
      ++st.rejected_flip;
      ++version_[e];  // stays out of the heap until its neighbourhood changes
      queued_[e] = 0;
      return false;
    }
    if (o_.enveloping && hits_cage(h, target_[e])) {
      ++st.rejected_intersection;
      ++version_[e];
      queued_[e] = 0;
      return false;
    }
    const auto keep = m_.to_vertex_handle(h), gone = m_.from_vertex_handle(h);
    for (auto fh : m_.vf_range(keep)) grid_.remove(fh.idx());
    for (auto fh : m_.vf_range(gone)) grid_.remove(fh.idx());
    Q_[keep.idx()] += Q_[gone.idx()];
    m_.collapse(h);
    const Eigen::Vector3d& x = target_[e];
    m_.set_point(keep, OMesh::Point(x.x(), x.y(), x.z()));
    for (auto fh : m_.vf_range(keep)) grid_insert(fh);
    // Re-evaluate the 2-ring: edges whose umbrella or endpoint Laplacians changed.
    // Edges at the kept vertex are re-evaluated now (their endpoint moved); the other 2-ring
    // edges, whose umbrella faces or endpoint Laplacians changed less, are marked and
    // re-evaluated when they reach the top of the heap (a collapse never uses a stale solution).
    for (auto e2 : m_.ve_range(keep)) {
      dirty_[e2.idx()] = 0;
      find_ve(e2.idx(), st);
    }
    for (auto w : m_.vv_range(keep))
      for (auto e2 : m_.ve_range(w))
        if (m_.from_vertex_handle(m_.halfedge_handle(e2, 0)) != keep &&
            m_.to_vertex_handle(m_.halfedge_handle(e2, 0)) != keep) {
          if (queued_[e2.idx()])
            dirty_[e2.idx()] = 1;
          else
            find_ve(e2.idx(), st);  // refused earlier: its changed neighbourhood earns a new try now
        }
    return true;
  }

  // V, F of a garbage-collected OpenMesh mesh.
  static Mesh to_mesh(const OMesh& m) {
    Mesh out;
    out.V.resize(static_cast<Eigen::Index>(m.n_vertices()), 3);
    for (auto vh : m.vertices()) out.V.row(vh.idx()) = ev(m.point(vh)).transpose();
    out.F.resize(static_cast<Eigen::Index>(m.n_faces()), 3);
    for (auto fh : m.faces()) {
      int k = 0;
      for (auto vh : m.fv_range(fh)) out.F(fh.idx(), k++) = vh.idx();
    }
    return out;
  }
  Mesh to_mesh() const { return to_mesh(m_); }

  void check_enclosure() const {
    OMesh copy = m_;
    copy.garbage_collection();
    const Mesh cage = to_mesh(copy);
    // Inside (winding number ≥ ½) or on the cage surface (where the winding number is undefined).
    const Eigen::VectorXd w = winding_numbers(cage, in_.V);
    const double eps2 = std::pow(1e-9 * diag_, 2);
    for (Eigen::Index i = 0; i < w.size(); ++i) {
      if (w(i) >= 0.5 - 1e-9) continue;
      const Eigen::Vector3d p = in_.V.row(i);
      double best = INFINITY;
      for (Eigen::Index f = 0; f < cage.F.rows() && best > eps2; ++f)
        best = std::min(best, point_triangle_distance_sq(p, cage.V.row(cage.F(f, 0)), cage.V.row(cage.F(f, 1)),
                                                         cage.V.row(cage.F(f, 2))));
      if (best > eps2)
        throw std::logic_error("simplify_envelope: input vertex " + std::to_string(i) +
                               " left the cage (winding number " + std::to_string(w(i)) + ")");
    }
  }

  // 3.1.4: a cage face is stuck when it touches the input (exact test); push its vertices
  // outward along the face normal by push_distance · bounding-box radius, repeatedly if needed.
  std::size_t push_out(Mesh& cage) const {
    return push_out_meeting_faces(cage, in_, o_.push_distance * 0.5 * diag_, 8);
  }

  struct Tri {
    int v[3];  // vertex ids, −1 for the new vertex
    double p[9];
    Eigen::Vector3d lo, hi;
  };
  // Scratch buffers reused by every candidate evaluation (the hot loop allocates nothing).
  std::vector<OMesh::FaceHandle> faces_buf_;
  Eigen::MatrixX3d A_buf_;
  Eigen::VectorXd b_buf_;
  mutable std::vector<std::pair<int, Eigen::Vector3d>> spoke_buf_;
  std::vector<Tri> fresh_buf_;
  // Per cage face (by index): vertex ids, corner coordinates and box, kept by grid_insert.
  std::vector<int> fid_;
  std::vector<double> fpos_;
  std::vector<Eigen::Vector3d> flo_, fhi_;
  std::vector<Eigen::Vector3d> fnormal_;  ///< unit normal (zero for a degenerate face)
  std::vector<double> foffset_;           ///< normal · first corner
  std::vector<unsigned> mark_;            ///< hits_cage's stamps per face
  unsigned stamp_ = 0;

  const Mesh& in_;
  CageOptions o_;
  OMesh m_;
  double diag_ = 1, lambda_ = 0;
  std::vector<Eigen::Matrix4d> Q_;
  std::vector<unsigned> version_;
  std::vector<char> dirty_;   ///< queued with a solution computed before its umbrella changed
  std::vector<char> queued_;  ///< has a valid heap entry (false after a refusal)
  std::vector<Eigen::Vector3d> target_;
  std::vector<char> fallback_;  ///< the queued solution is a far placement's fallback
  static constexpr double kFallback = 1e290;
  std::vector<double> error_;
  std::priority_queue<Candidate, std::vector<Candidate>, std::greater<Candidate>> heap_;
  FaceGrid grid_;
  std::unique_ptr<MeshIndex> index_;  ///< the input, for reach(); set when the tail starts
};

}  // namespace

SimplifiedCage simplify_envelope(const Mesh& input, const CageOptions& options) {
  const MeshReport rep = check_mesh(input);
  if (!rep.closed() || !rep.manifold() || !rep.oriented() || rep.signed_volume <= 0)
    throw InvalidInput("simplify_envelope: input must be a closed, manifold, outward-oriented triangle mesh (" +
                       rep.summary() + ")");
  if (options.target_vertices < 4) throw InvalidInput("simplify_envelope: a cage needs at least 4 vertices");
  if (static_cast<std::size_t>(options.target_vertices) > rep.vertices - rep.unreferenced_vertices)
    throw InvalidInput("simplify_envelope: " + std::to_string(options.target_vertices) +
                       " vertices requested but the input has only " +
                       std::to_string(rep.vertices - rep.unreferenced_vertices));
  if (rep.unreferenced_vertices) throw InvalidInput("simplify_envelope: input has unreferenced vertices");
  SimplifiedCage r;
  Simplifier s(input, options);
  r.cage = s.run(r.stats);
  return r;
}

}  // namespace sd
