// 2D cages: simplification ([seed-cage] §3.1 with edges), push-out (3.1.4) and CSIR (3.2). See polygon/cage2d.h.
#include <sd/core/cage/qp3.h>
#include <sd/core/error.h>
#include <sd/core/polygon/cage2d.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <queue>

namespace sd {

namespace {

using V2 = Eigen::Vector2d;

double cross(const V2& a, const V2& b) { return a.x() * b.y() - a.y() * b.x(); }
double orient(const V2& a, const V2& b, const V2& c) { return cross(b - a, c - a); }

// Outward unit normal of the edge a→b of a counter-clockwise polygon.
V2 normal(const V2& a, const V2& b) {
  const V2 d = b - a;
  const double l = d.norm();
  return l > 0 ? V2(d.y() / l, -d.x() / l) : V2::Zero();
}

// Proper crossing of the open segments (strictly opposite orientations on both).
bool crosses(const V2& a, const V2& b, const V2& c, const V2& d) {
  const double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  return ((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0));
}

// Any contact between closed segments, with a tolerance (floating point; exact checks are in
// cage2d_exact.cpp).
bool meet(const V2& a, const V2& b, const V2& c, const V2& d, double tol) {
  if (crosses(a, b, c, d)) return true;
  return point_segment_distance(a, c, d) <= tol || point_segment_distance(b, c, d) <= tol ||
         point_segment_distance(c, a, b) <= tol || point_segment_distance(d, a, b) <= tol;
}

// Winding number of a closed polyline around p (sum of signed angles / 2π, rounded).
int winding(const std::vector<V2>& poly, const V2& p) {
  double total = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const V2 a = poly[i] - p, b = poly[(i + 1) % poly.size()] - p;
    total += std::atan2(cross(a, b), a.dot(b));
  }
  return static_cast<int>(std::lround(total / (2 * M_PI)));
}

std::vector<V2> to_list(const Polygon2& p) {
  std::vector<V2> v(static_cast<std::size_t>(p.size()));
  for (Eigen::Index i = 0; i < p.size(); ++i) v[static_cast<std::size_t>(i)] = p.V.row(i).transpose();
  return v;
}
Polygon2 from_list(const std::vector<V2>& v) {
  Polygon2 p;
  p.V.resize(static_cast<Eigen::Index>(v.size()), 2);
  for (std::size_t i = 0; i < v.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  return p;
}

struct ModelIndex {
  std::vector<V2> v;
  std::vector<Eigen::Vector4d> box;  // per edge: min x, min y, max x, max y
  double diag = 1;
  explicit ModelIndex(const Polygon2& m) : v(to_list(m)) {
    for (std::size_t i = 0; i < v.size(); ++i) {
      const V2 a = v[i], b = v[(i + 1) % v.size()];
      box.emplace_back(std::min(a.x(), b.x()), std::min(a.y(), b.y()), std::max(a.x(), b.x()), std::max(a.y(), b.y()));
    }
    diag = (m.V.colwise().maxCoeff() - m.V.colwise().minCoeff()).norm();
  }
  bool crossed_by(const V2& a, const V2& b) const {
    const Eigen::Vector4d s(std::min(a.x(), b.x()), std::min(a.y(), b.y()), std::max(a.x(), b.x()),
                            std::max(a.y(), b.y()));
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (box[i](0) > s(2) || box[i](2) < s(0) || box[i](1) > s(3) || box[i](3) < s(1)) continue;
      if (crosses(a, b, v[i], v[(i + 1) % v.size()])) return true;
    }
    return false;
  }
  bool strictly_inside(const V2& p) const {
    // Crossing parity with a horizontal ray; points on the boundary count as outside.
    bool in = false;
    for (std::size_t i = 0; i < v.size(); ++i) {
      const V2 a = v[i], b = v[(i + 1) % v.size()];
      if (point_segment_distance(p, a, b) <= 1e-12 * diag) return false;
      if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y()))
        in = !in;
    }
    return in;
  }
  double distance(const V2& p) const {
    double d = INFINITY;
    for (std::size_t i = 0; i < v.size(); ++i) d = std::min(d, point_segment_distance(p, v[i], v[(i + 1) % v.size()]));
    return d;
  }
};

class PolygonSimplifier {
 public:
  PolygonSimplifier(const Polygon2& model, const Cage2dOptions& o, Cage2dStats& st) : o_(o), st_(st), index_(model) {
    pos_ = to_list(model);
    const std::size_t n = pos_.size();
    prev_.resize(n), next_.resize(n), version_.assign(n, 0), alive_.assign(n, 1), Q_.assign(n, Eigen::Matrix3d::Zero());
    for (std::size_t i = 0; i < n; ++i) prev_[i] = (i + n - 1) % n, next_[i] = (i + 1) % n;
    for (std::size_t i = 0; i < n; ++i) {
      const V2 a = pos_[i], b = pos_[next_[i]];
      const V2 nn = normal(a, b);
      const Eigen::Vector3d p(nn.x(), nn.y(), -nn.dot(a));
      const Eigen::Matrix3d q = (b - a).norm() * p * p.transpose();
      Q_[i] += q;
      Q_[next_[i]] += q;
    }
    count_ = n;
    diag_ = index_.diag;
    for (std::size_t i = 0; i < n; ++i) evaluate(i);
  }

  Polygon2 run() {
    const std::size_t target = static_cast<std::size_t>(std::max(3, o_.target_vertices));
    const double tol = o_.tolerance * diag_ * diag_;
    st_.stop_reason = "target reached";
    while (count_ > target) {
      if (heap_.empty()) {
        st_.stop_reason = "no valid collapse left";
        break;
      }
      const Entry e = heap_.top();
      heap_.pop();
      if (!alive_[e.v] || version_[e.v] != e.version) continue;
      if (!std::isfinite(e.priority)) {
        st_.stop_reason = "no valid collapse left";
        break;
      }
      if (error_of(e.v) > tol) {
        st_.stop_reason = "tolerance reached";
        break;
      }
      if (!try_collapse(e.v)) {
        ++version_[e.v];  // stays refused until a neighbour changes
        parked_.push_back(e.v);
      }
    }
    std::vector<V2> out;
    std::size_t start = 0;
    while (!alive_[start]) ++start;
    std::size_t v = start;
    do {
      out.push_back(pos_[v]);
      v = next_[v];
    } while (v != start);
    return from_list(out);
  }

 private:
  struct Entry {
    double priority;
    std::size_t v;
    unsigned version;
    bool operator<(const Entry& o) const { return priority > o.priority; }
  };

  double error_of(std::size_t i) const { return err_[i]; }

  void evaluate(std::size_t i) {
    if (target_.size() < pos_.size()) target_.resize(pos_.size()), err_.resize(pos_.size());
    const std::size_t j = next_[i], p = prev_[i], q = next_[j];
    double priority = INFINITY, error = INFINITY;
    V2 x = 0.5 * (pos_[i] + pos_[j]);
    if (count_ > 3) {
      const V2 umb[3][2] = {{pos_[p], pos_[i]}, {pos_[i], pos_[j]}, {pos_[j], pos_[q]}};
      Eigen::Matrix<double, 3, 3> A;
      Eigen::Vector3d b;
      for (int k = 0; k < 3; ++k) {
        const V2 nn = normal(umb[k][0], umb[k][1]);
        A.row(k) << nn.x(), nn.y(), 0;
        b(k) = nn.dot(umb[k][0]);
      }
      const Eigen::Matrix3d Q = Q_[i] + Q_[j];
      const double lambda = o_.regularizer * std::max(Q(0, 0) + Q(1, 1), 1e-30);
      Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
      H.topLeftCorner<2, 2>() = 2.0 * (Q.topLeftCorner<2, 2>() + lambda * Eigen::Matrix2d::Identity());
      H(2, 2) = 1;
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      g.head<2>() = 2.0 * (Q.block<2, 1>(0, 2) - lambda * x);
      const Qp3Result r = solve_qp3(H, g, A, b, 1e-12 * (1 + diag_));
      // Nearly opposite neighbour edges (the end of a thin band) make the QP's optimum shoot far
      // out; a replacing vertex farther from the old umbrella than ¾ of its length is treated
      // like the paper's singular case (never chosen) instead of leaving a spike in the cage.
      const double chain = (pos_[i] - pos_[p]).norm() + (pos_[j] - pos_[i]).norm() + (pos_[q] - pos_[j]).norm();
      const V2 xr = r.x.head<2>();
      const double off_chain =
          std::min({point_segment_distance(xr, pos_[p], pos_[i]), point_segment_distance(xr, pos_[i], pos_[j]),
                    point_segment_distance(xr, pos_[j], pos_[q])});
      if (r.feasible && off_chain > 0.75 * chain) {
        ++st_.singular_edges;
      } else if (r.feasible) {
        x = r.x.head<2>();
        const Eigen::Vector3d xb(x.x(), x.y(), 1);
        error = std::max(0.0, xb.dot(Q * xb));
        priority = error;
        if (o_.use_sc) {
          const V2 ci = pos_[i] - 0.5 * (pos_[p] + pos_[j]), cj = pos_[j] - 0.5 * (pos_[i] + pos_[q]);
          priority *= ci.norm() * (x - pos_[i]).norm() + cj.norm() * (x - pos_[j]).norm();
        }
        if (o_.use_sn) {
          const double s = (normal(pos_[p], x) + normal(x, pos_[q])).squaredNorm();
          priority *= 2.0 / std::max(s, 1e-300);
        }
      } else {
        ++st_.singular_edges;
      }
    }
    target_[i] = x;
    err_[i] = error;
    heap_.push({priority, i, version_[i]});
  }

  bool try_collapse(std::size_t i) {
    const std::size_t j = next_[i], p = prev_[i], q = next_[j];
    const V2 x = target_[i];
    const double tiny = 1e-12 * diag_;
    // Degenerate or folded new umbrella.
    if ((x - pos_[p]).norm() <= tiny || (x - pos_[q]).norm() <= tiny ||
        (std::abs(orient(pos_[p], x, pos_[q])) <= tiny * diag_ && (pos_[p] - x).dot(pos_[q] - x) > 0)) {
      ++st_.rejected_fold;
      return false;
    }
    // The new edges must not cross the model, nor enter it.
    if (index_.crossed_by(pos_[p], x) || index_.crossed_by(x, pos_[q]) || index_.strictly_inside(x) ||
        index_.strictly_inside(0.5 * (pos_[p] + x)) || index_.strictly_inside(0.5 * (x + pos_[q]))) {
      ++st_.rejected_model;
      return false;
    }
    if (!o_.csir) {
      // Refuse any contact with the rest of the cage.
      for (std::size_t a = next_[q]; a != p; a = next_[a]) {
        const std::size_t b = next_[a];
        const bool touches_p = b == p, touches_q = a == q;
        for (int k = 0; k < 2; ++k) {
          const V2 s0 = k == 0 ? pos_[p] : x, s1 = k == 0 ? x : pos_[q];
          // Edges sharing an endpoint with the new edge may only meet it there.
          if ((k == 0 && touches_p) || (k == 1 && touches_q)) {
            const V2 shared = k == 0 ? pos_[p] : pos_[q];
            const V2 other = k == 0 ? pos_[a] : pos_[b];
            const V2 mine = x;
            if (std::abs(orient(shared, mine, other)) <= tiny * diag_ && (mine - shared).dot(other - shared) > 0) {
              ++st_.rejected_self;
              return false;
            }
            continue;
          }
          if (meet(s0, s1, pos_[a], pos_[b], tiny)) {
            ++st_.rejected_self;
            return false;
          }
        }
      }
    }
    pos_[i] = x;
    Q_[i] += Q_[j];
    alive_[j] = 0;
    next_[i] = q;
    prev_[q] = i;
    --count_;
    ++st_.collapses;
    for (std::size_t v : {prev_[p], p, i, q}) {
      ++version_[v];
      evaluate(v);
    }
    // Refused candidates get another chance now that the cage changed.
    for (std::size_t v : parked_)
      if (alive_[v]) ++version_[v], evaluate(v);
    parked_.clear();
    return true;
  }

  Cage2dOptions o_;
  Cage2dStats& st_;
  ModelIndex index_;
  std::vector<V2> pos_, target_;
  std::vector<double> err_;
  std::vector<std::size_t> prev_, next_, parked_;
  std::vector<unsigned> version_;
  std::vector<char> alive_;
  std::vector<Eigen::Matrix3d> Q_;
  std::priority_queue<Entry> heap_;
  std::size_t count_ = 0;
  double diag_ = 1;
};

// Push-out (3.1.4): edges meeting the model move outward along their normal, a few rounds.
std::size_t push_out(std::vector<V2>& cage, const ModelIndex& model, double distance) {
  std::size_t pushes = 0;
  const double tol = 1e-9 * model.diag;
  for (int round = 0; round < 8; ++round) {
    std::vector<V2> move(cage.size(), V2::Zero());
    bool any = false;
    for (std::size_t i = 0; i < cage.size(); ++i) {
      const std::size_t j = (i + 1) % cage.size();
      bool stuck = false;
      for (std::size_t k = 0; k < model.v.size() && !stuck; ++k)
        stuck = meet(cage[i], cage[j], model.v[k], model.v[(k + 1) % model.v.size()], tol);
      if (!stuck) continue;
      const V2 n = normal(cage[i], cage[j]);
      move[i] += n, move[j] += n;
      any = true;
      ++pushes;
    }
    if (!any) break;
    for (std::size_t i = 0; i < cage.size(); ++i)
      if (move[i].squaredNorm() > 0) cage[i] += distance * move[i].normalized();
  }
  return pushes;
}

struct Crossing {
  std::size_t e[2];  // edge indices (start vertices), e[0] < e[1]
  double t[2];       // parameters along them
  V2 p;
};

std::vector<Crossing> find_crossings(const std::vector<V2>& c, bool& touching) {
  std::vector<Crossing> out;
  touching = false;
  const std::size_t n = c.size();
  double diag = 0;
  for (const V2& v : c) diag = std::max(diag, (v - c[0]).norm());
  const double tol = 1e-12 * diag;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;
      const V2 a = c[i], b = c[(i + 1) % n], d0 = c[j], d1 = c[(j + 1) % n];
      if (crosses(a, b, d0, d1)) {
        const double den = cross(b - a, d1 - d0);
        const double ti = cross(d0 - a, d1 - d0) / den, tj = cross(d0 - a, b - a) / den;
        out.push_back({{i, j}, {ti, tj}, a + ti * (b - a)});
      } else if (meet(a, b, d0, d1, tol)) {
        touching = true;
      }
    }
  return out;
}

}  // namespace

PolygonCage simplify_polygon_envelope(const Polygon2& model, const Cage2dOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (model.size() < 3) throw InvalidInput("polygon cage: the model needs at least 3 vertices");
  if (!is_simple_polygon(model)) throw InvalidInput("polygon cage: the model polygon crosses itself");
  if (!(signed_area(model) > 0))
    throw InvalidInput("polygon cage: the model must be counter-clockwise with positive area");
  if (o.target_vertices < 3) throw InvalidInput("polygon cage: at least 3 cage vertices are needed");
  if (o.target_vertices > model.size())
    throw InvalidInput("polygon cage: " + std::to_string(o.target_vertices) +
                       " vertices requested but the model has only " + std::to_string(model.size()));
  PolygonCage r;
  Cage2dStats& st = r.stats;
  st.input_vertices = static_cast<std::size_t>(model.size());
  PolygonSimplifier s(model, o, st);
  Polygon2 cage = s.run();
  if (o.push_out) {
    std::vector<V2> c = to_list(cage);
    const ModelIndex index(model);
    st.stuck_edges += push_out(c, index, o.push_distance * 0.5 * index.diag);
    cage = from_list(c);
  }
  st.coarse_vertices = static_cast<std::size_t>(cage.size());
  st.output_vertices = st.coarse_vertices;
  st.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.cage = std::move(cage);
  return r;
}

namespace {

// One round of CSIR on a cage with crossings: the crossings' occurrences along the cage, the
// lenses and loops they form (smallest first), and the repair of the first one that can be
// repaired. Each step returns an empty string on success, else why it cannot go on.
class CsirRound {
 public:
  CsirRound(const std::vector<V2>& cage, const std::vector<Crossing>& xs, const ModelIndex& model)
      : cage_(cage), xs_(xs), model_(model), n_(cage.size()) {
    for (std::size_t k = 0; k < xs.size(); ++k)
      for (int sd = 0; sd < 2; ++sd) occ_.push_back({static_cast<double>(xs[k].e[sd]) + xs[k].t[sd], k, sd});
    std::sort(occ_.begin(), occ_.end(), [](const Occ& a, const Occ& b) { return a.s < b.s; });
    m_ = occ_.size();
  }

  // Kinks (the same crossing twice in a row: a self-loop) and lenses (the same pair of crossings
  // twice: an overlap), by the number of cage vertices they enclose.
  struct Candidate {
    std::size_t len, A, B;
    bool lens;
  };
  std::vector<Candidate> classify() const {
    std::map<std::pair<std::size_t, std::size_t>, std::vector<std::size_t>> pairs;
    std::vector<Candidate> cands;
    for (std::size_t a = 0; a < m_; ++a) {
      const std::size_t x0 = occ_[a].x, x1 = occ_[(a + 1) % m_].x;
      if (x0 == x1) {
        cands.push_back({between(a).size(), a, a, false});
        continue;
      }
      pairs[{std::min(x0, x1), std::max(x0, x1)}].push_back(a);
    }
    for (const auto& [key, pos] : pairs)
      if (pos.size() == 2) cands.push_back({between(pos[0]).size() + between(pos[1]).size(), pos[0], pos[1], true});
    std::sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) { return a.len < b.len; });
    return cands;
  }

  // Tries the candidates in order; on success the repaired cage is in `out`.
  std::string repair_first(const std::vector<Candidate>& cands, Cage2dStats& st, std::vector<V2>& out) {
    std::string why;
    for (const Candidate& c : cands) {
      remove_.assign(n_, 0);
      insert_.clear();
      split_points_.clear();
      why = c.lens ? repair_lens(c.A, c.B) : cut_loop(c.A);
      if (why.empty()) {
        ++(c.lens ? st.csir_lenses : st.csir_kinks);
        out = rebuild();
        return split_crossings(out);
      }
    }
    return cands.empty() ? "crossings that form no lens or loop" : why;
  }

 private:
  struct Occ {
    double s;       // position along the cage (edge index + parameter)
    std::size_t x;  // crossing
    int side;       // which of its two edges
  };

  // Vertices strictly between occurrences a and a+1 (cyclically).
  std::vector<std::size_t> between(std::size_t a) const {
    std::vector<std::size_t> idx;
    const std::size_t e0 = xs_[occ_[a].x].e[occ_[a].side], e1 = xs_[occ_[(a + 1) % m_].x].e[occ_[(a + 1) % m_].side];
    const bool wraps = (a + 1) % m_ == 0;
    if (!wraps && e0 == e1) return idx;
    std::size_t v = (e0 + 1) % n_;
    for (std::size_t guard = 0; guard < n_; ++guard) {
      idx.push_back(v);
      if (v == e1) break;
      v = (v + 1) % n_;
    }
    return idx;
  }

  // Theorem 1 of [seed-cage] §3.2 on the lens between occurrences A and B: the two chains are
  // replaced cross-wise by broken lines of the constrained Delaunay strip of Ω.
  std::string repair_lens(std::size_t A, std::size_t B) {
    const std::vector<std::size_t> ch[2] = {between(A), between(B)};
    const std::size_t X = occ_[A].x;
    // Loop: chain A from its first crossing to its second, then chain B back.
    std::vector<V2> loop{xs_[X].p};
    std::vector<int> from_chain{-1};  // which chain each loop point came from (-1: crossing)
    for (std::size_t v : ch[0]) loop.push_back(cage_[v]), from_chain.push_back(0);
    const std::size_t Y = occ_[(A + 1) % m_].x;
    loop.push_back(xs_[Y].p), from_chain.push_back(-2);
    std::vector<std::size_t> chb = ch[1];
    if (occ_[B].x != Y) std::reverse(chb.begin(), chb.end());  // chain B must start at Y
    for (std::size_t v : chb) loop.push_back(cage_[v]), from_chain.push_back(1);
    V2 inside;
    if (!detail::interior_point(loop, inside) &&
        !detail::interior_point(std::vector<V2>(loop.rbegin(), loop.rend()), inside))
      return "an overlap region is not a simple polygon";
    const int w = winding(cage_, inside);
    if (w != 2) return "a crossing pair bounds a region of winding number " + std::to_string(w) + ", not an overlap";
    for (const V2& mv : model_.v)
      if (winding(loop, mv) != 0) return "an overlap region holds part of the model";
    // ∂Ω counter-clockwise with p_u = X first.
    double area = 0;
    for (std::size_t k = 0; k < loop.size(); ++k) area += cross(loop[k], loop[(k + 1) % loop.size()]);
    std::vector<V2> omega = loop;
    std::vector<int> src = from_chain;
    if (area < 0) {
      std::reverse(omega.begin() + 1, omega.end());
      std::reverse(src.begin() + 1, src.end());
    }
    std::size_t pd = 0;
    for (std::size_t k = 1; k < src.size(); ++k)
      if (src[k] == -2) pd = k;
    // The chain on the V_l side (counter-clockwise from p_u to p_d).
    const int left_chain = pd > 1 ? src[1] : (src[pd + 1] == 0 ? 1 : 0);
    std::vector<std::vector<V2>> R;
    if (!detail::csir_broken_lines(omega, pd, {1.0 / 3.0, 2.0 / 3.0}, R))
      return "the triangulation of an overlap gives no strip";
    // The V_l side belongs to the cage part reaching over from the right: it retreats to the
    // line near V_r (t = 2/3); the other chain to the line near V_l (t = 1/3).
    std::vector<V2> line[2];
    line[left_chain] = R[1];
    line[1 - left_chain] = R[0];
    // Lines run p_u (X) → p_d (Y); chain A runs X → Y, chain B Y → X.
    std::reverse(line[1].begin(), line[1].end());
    const V2 px = xs_[X].p, py = xs_[Y].p;
    // Chain B in cage order: from occ B's crossing to occ B+1's crossing.
    const bool b_starts_at_y = occ_[B].x == Y;
    std::vector<V2> bline = line[1];  // runs Y → X
    if (!b_starts_at_y) std::reverse(bline.begin(), bline.end());
    std::vector<V2> newa{px};
    newa.insert(newa.end(), line[0].begin(), line[0].end());
    newa.push_back(py);
    std::vector<V2> newb{b_starts_at_y ? py : px};
    newb.insert(newb.end(), bline.begin(), bline.end());
    newb.push_back(b_starts_at_y ? px : py);
    split_points_ = {px, py};
    for (std::size_t v : ch[0]) remove_[v] = 1;
    for (std::size_t v : ch[1]) remove_[v] = 1;
    insert_.emplace_back(xs_[occ_[A].x].e[occ_[A].side], newa);
    insert_.emplace_back(xs_[occ_[B].x].e[occ_[B].side], newb);
    return {};
  }

  // A small self-loop is cut off at its crossing.
  std::string cut_loop(std::size_t A) {
    const std::vector<std::size_t> ch = between(A);
    std::vector<V2> loop{xs_[occ_[A].x].p};
    for (std::size_t v : ch) loop.push_back(cage_[v]);
    for (const V2& mv : model_.v)
      if (winding(loop, mv) != 0) return "a self-loop of the cage holds part of the model";
    for (std::size_t v : ch) remove_[v] = 1;
    insert_.emplace_back(xs_[occ_[A].x].e[occ_[A].side], std::vector<V2>{xs_[occ_[A].x].p});
    return {};
  }

  // The cage with the removed vertices gone and each insertion after the start vertex of the edge
  // holding its first crossing; records where the split points p_u, p_d landed.
  std::vector<V2> rebuild() {
    std::vector<V2> out;
    split_at_.clear();
    for (std::size_t v = 0; v < n_; ++v) {
      if (!remove_[v]) out.push_back(cage_[v]);
      for (const auto& [after, pts] : insert_)
        if (after == v) {
          if (!split_points_.empty()) {
            split_at_.emplace_back(out.size(), -1);
            split_at_.emplace_back(out.size() + pts.size() - 1, +1);
          }
          out.insert(out.end(), pts.begin(), pts.end());
        }
    }
    return out;
  }

  // Split p_u and p_d: each pass slides by δ along its outer arm (the part of the old cage edge
  // outside the lens), so the outer edge keeps its line and only the first segment of the broken
  // line turns a little; δ is halved until that segment stays clear of the model and the cage.
  std::string split_crossings(std::vector<V2>& out) const {
    for (const auto& [k, outer] : split_at_) {
      const std::size_t N = out.size();
      const V2 P = out[k], far = out[(k + (outer < 0 ? N - 1 : 1)) % N], in = out[(k + (outer < 0 ? 1 : N - 1)) % N];
      double delta = std::min({0.25 * (far - P).norm(), 0.25 * (in - P).norm(), 0.2 * model_.distance(P)});
      const V2 dir = (far - P).normalized();
      bool placed = false;
      for (int h = 0; h < 40 && !placed; ++h, delta *= 0.5) {
        const V2 c = P + delta * dir;
        bool clear = !model_.crossed_by(c, in) && (c - in).norm() > 0;
        for (std::size_t e = 0; e < N && clear; ++e) {
          const std::size_t f = (e + 1) % N;
          if (e == k || f == k || e == (k + N - 1) % N || f == (k + 1) % N) continue;
          if (crosses(c, in, out[e], out[f])) clear = false;
        }
        if (clear) out[k] = c, placed = true;
      }
      if (!placed) return "no room to split a crossing point";
    }
    return {};
  }

  const std::vector<V2>& cage_;
  const std::vector<Crossing>& xs_;
  const ModelIndex& model_;
  const std::size_t n_;
  std::vector<Occ> occ_;
  std::size_t m_ = 0;
  std::vector<char> remove_;
  std::vector<std::pair<std::size_t, std::vector<V2>>> insert_;  // after vertex index: points
  std::vector<V2> split_points_;                                 // points the new cage passes twice
  std::vector<std::pair<std::size_t, int>> split_at_;            // index in the rebuilt cage, outer arm
};

}  // namespace

CsirRepair remove_polygon_self_intersections(const Polygon2& cage_poly, const Polygon2& model_poly) {
  CsirRepair r;
  Cage2dStats st;  // counts of the rounds
  std::vector<V2> cage = to_list(cage_poly);
  const ModelIndex model(model_poly);
  const long before = static_cast<long>(cage.size());
  auto finish = [&](const std::string& why) {
    r.ok = why.empty();
    r.why = why;
    r.lenses = st.csir_lenses;
    r.loops = st.csir_kinks;
    if (r.ok) {
      r.added_vertices = static_cast<long>(cage.size()) - before;
      r.cage = from_list(cage);
    }
    return r;
  };
  for (int round = 0; round < 500; ++round) {
    bool touching = false;
    const std::vector<Crossing> xs = find_crossings(cage, touching);
    if (round == 0) r.coarse_crossings = xs.size();
    if (touching) return finish("the cage touches itself without crossing");
    if (xs.empty()) return finish({});
    CsirRound cr(cage, xs, model);
    std::vector<V2> repaired;
    const std::string failed = cr.repair_first(cr.classify(), st, repaired);
    if (!failed.empty()) return finish(failed);
    cage = std::move(repaired);
  }
  return finish("too many CSIR rounds");
}

PolygonCage build_polygon_cage(const Polygon2& model, const Cage2dOptions& o) {
  PolygonCage coarse = simplify_polygon_envelope(model, o);
  if (!o.csir) return coarse;
  Cage2dStats& st = coarse.stats;
  const auto t0 = std::chrono::steady_clock::now();
  const CsirRepair repair = remove_polygon_self_intersections(coarse.cage, model);
  st.coarse_crossings = repair.coarse_crossings;
  st.csir_lenses = repair.lenses;
  st.csir_kinks = repair.loops;
  bool ok = repair.ok;
  std::string why = repair.why;
  if (ok) {
    const PolygonCageCheck check = verify_polygon_cage(repair.cage, model);
    if (!check.ok()) ok = false, why = "after CSIR: " + check.verdict();
  }
  st.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (ok) {
    st.csir_added_vertices = repair.added_vertices;
    st.output_vertices = static_cast<std::size_t>(repair.cage.size());
    return {repair.cage, st};
  }
  // Rebuild with self-overlaps refused at collapse time.
  Cage2dOptions strict = o;
  strict.csir = false;
  PolygonCage out = simplify_polygon_envelope(model, strict);
  out.stats.fell_back = true;
  out.stats.fallback_reason = why;
  out.stats.coarse_crossings = st.coarse_crossings;
  out.stats.csir_lenses = st.csir_lenses;
  out.stats.csir_kinks = st.csir_kinks;
  out.stats.seconds += st.seconds;
  return out;
}

}  // namespace sd
