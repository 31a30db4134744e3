#include <sd/core/coords/check.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <type_traits>

#ifdef SD_HAVE_MVEC
#include <immintrin.h>
// glibc's vector math library (libmvec, x86-64 vector ABI): 2, 4 or 8 atan2 per call (SSE4, AVX2,
// AVX-512; ≤ 4 ulp), the widest this CPU runs chosen once at run time.
extern "C" __m128d _ZGVbN2vv_atan2(__m128d y, __m128d x);
extern "C" __attribute__((target("avx2"))) __m256d _ZGVdN4vv_atan2(__m256d y, __m256d x);
extern "C" __attribute__((target("avx512f"))) __m512d _ZGVeN8vv_atan2(__m512d y, __m512d x);
#endif
#include <utility>

namespace sd {

namespace {
// Per-edge record in Scratch::edge.
enum : int { kN = 0, kG = 3, kKappa = 6, kTheta = 7, kSin = 8, kStride = 9 };
constexpr double kEpsVertex = 1e-12;  // × cage size: "at a vertex"
constexpr double kEpsAngle = 1e-12;   // π − ½Σθ below this: on the face
constexpr double kEpsPlane = 1e-15;   // |u0·(u1×u2)| below this: in the face's plane, outside it
// Retry in extended precision when the estimated relative error of Σŵ exceeds this × ε: on a
// coarse sphere cage it retries no interior point, 0.1 % of points half a cage size outside and
// 44 % of points two cage sizes away, where double alone reaches 1e-7 linear-precision error
// (1.4e-10 with the retry). Gaussians sampled on the demo creature's surface: binding 5.7 s with
// the cruder per-face test that retried many near-surface points, 3.1 s with this one.
constexpr double kMaxLoss = 1e6;
}  // namespace

MvcEvaluator::MvcEvaluator(const Mesh& cage, const std::string& what) : cage_(cage) {
  check_cage(cage_, what);
  scale_ = (cage_.V.colwise().maxCoeff() - cage_.V.colwise().minCoeff()).norm();
  std::map<std::pair<int, int>, int> index;
  std::vector<std::pair<int, int>> edges;
  face_edge_.resize(cage_.F.rows(), 3);
  face_sign_.resize(cage_.F.rows(), 3);
  for (Eigen::Index f = 0; f < cage_.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = cage_.F(f, (k + 1) % 3), b = cage_.F(f, (k + 2) % 3);
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      auto [it, fresh] = index.emplace(key, static_cast<int>(edges.size()));
      if (fresh) edges.push_back(key);
      face_edge_(f, k) = it->second;
      face_sign_(f, k) = a < b ? 1 : -1;
    }
  edges_.resize(static_cast<Eigen::Index>(edges.size()), 2);
  for (std::size_t e = 0; e < edges.size(); ++e)
    edges_.row(static_cast<Eigen::Index>(e)) << edges[e].first, edges[e].second;
}

namespace {
template <class T>
using V3 = Eigen::Matrix<T, 3, 1>;
enum { kDone = 0, kSpecial = 1, kIllConditioned = 2 };

// out[stride·i + offset] = atan2(y[i], x[i]).
void batch_atan2(const long double* y, const long double* x, Eigen::Index n, long double* out, int stride, int offset) {
  for (Eigen::Index i = 0; i < n; ++i) out[stride * i + offset] = std::atan2(y[i], x[i]);
}
#ifdef SD_HAVE_MVEC
// Each does the leading multiple of its width and returns how many it did.
__attribute__((target("avx512f"))) Eigen::Index atan2_by_8(const double* y, const double* x, Eigen::Index n,
                                                           double* out, int stride, int offset) {
  Eigen::Index i = 0;
  for (; i + 8 <= n; i += 8) {
    alignas(64) double r[8];
    _mm512_store_pd(r, _ZGVeN8vv_atan2(_mm512_loadu_pd(y + i), _mm512_loadu_pd(x + i)));
    for (int k = 0; k < 8; ++k) out[stride * (i + k) + offset] = r[k];
  }
  return i;
}
__attribute__((target("avx2"))) Eigen::Index atan2_by_4(const double* y, const double* x, Eigen::Index n, double* out,
                                                        int stride, int offset) {
  Eigen::Index i = 0;
  for (; i + 4 <= n; i += 4) {
    alignas(32) double r[4];
    _mm256_store_pd(r, _ZGVdN4vv_atan2(_mm256_loadu_pd(y + i), _mm256_loadu_pd(x + i)));
    for (int k = 0; k < 4; ++k) out[stride * (i + k) + offset] = r[k];
  }
  return i;
}
const int kAtan2Width = __builtin_cpu_supports("avx512f") ? 8 : __builtin_cpu_supports("avx2") ? 4 : 2;
#endif

void batch_atan2(const double* y, const double* x, Eigen::Index n, double* out, int stride, int offset) {
  Eigen::Index i = 0;
#ifdef SD_HAVE_MVEC
  if (kAtan2Width == 8)
    i = atan2_by_8(y, x, n, out, stride, offset);
  else if (kAtan2Width == 4)
    i = atan2_by_4(y, x, n, out, stride, offset);
  for (; i + 2 <= n; i += 2) {
    alignas(16) double r[2];
    _mm_store_pd(r, _ZGVbN2vv_atan2(_mm_loadu_pd(y + i), _mm_loadu_pd(x + i)));
    out[stride * i + offset] = r[0];
    out[stride * (i + 1) + offset] = r[1];
  }
#endif
  for (; i < n; ++i) out[stride * i + offset] = std::atan2(y[i], x[i]);
}
}  // namespace

// Returns kDone (w, grad, omega set), kSpecial (at a vertex or on a face: w set) or
// kIllConditioned (T = double lost too many digits to cancellation: nothing set).
template <class T>
int MvcEvaluator::run(const Eigen::Vector3d& x0, double* w, double* grad, std::vector<T>& work, bool classify,
                      double& omega) const {
  using std::abs, std::atan2, std::sqrt;
  const Eigen::Index nv = cage_.V.rows(), ne = edges_.rows(), nf = cage_.F.rows();
  work.resize(static_cast<std::size_t>(3 * nv + nv + kStride * ne + nv + 3 * nv + 2 * ne));
  T* U = work.data();
  T* D = U + 3 * nv;
  T* EDGE = D + nv;
  T* WH = EDGE + kStride * ne;
  T* GH = WH + nv;
  const V3<T> x = x0.cast<T>();
  auto vert = [&](Eigen::Index i) { return V3<T>(cage_.V.row(i).transpose().cast<T>()); };
  for (Eigen::Index i = 0; i < nv; ++i) {
    const V3<T> p = vert(i) - x;
    D[i] = p.norm();
    if (D[i] < T(kEpsVertex * scale_)) {
      std::fill(w, w + nv, 0.0);
      w[i] = 1;  // at a vertex: its delta
      return kSpecial;
    }
    Eigen::Map<V3<T>>(U + 3 * i) = p / D[i];
  }
  // Edge angles θ = atan2(|u_a × u_b|, u_a · u_b): sines and cosines first, then all the
  // arctangents in one batch (two at a time through glibc's vector math where available).
  T* SN = GH + 3 * nv;
  T* CS = SN + ne;
  for (Eigen::Index e = 0; e < ne; ++e) {
    const int a = edges_(e, 0), b = edges_(e, 1);
    const V3<T> ua = Eigen::Map<const V3<T>>(U + 3 * a), ub = Eigen::Map<const V3<T>>(U + 3 * b);
    const V3<T> c = ua.cross(ub);
    T* E = EDGE + kStride * e;
    Eigen::Map<V3<T>>(E + kN) = c;
    SN[e] = c.norm();
    CS[e] = ua.dot(ub);
  }
  batch_atan2(SN, CS, ne, EDGE, kStride, kTheta);
  for (Eigen::Index e = 0; e < ne; ++e) {
    const int a = edges_(e, 0), b = edges_(e, 1);
    T* E = EDGE + kStride * e;
    const T sn = SN[e], theta = E[kTheta];
    E[kSin] = sn;
    Eigen::Map<V3<T>> N(E + kN), G(E + kG);
    if (sn > T(1e-12)) {
      N /= sn;
      if (grad) {
        const V3<T> ua = Eigen::Map<const V3<T>>(U + 3 * a), ub = Eigen::Map<const V3<T>>(U + 3 * b);
        const T kappa = theta / (sn * D[a] * D[b]);  // θ / |p_a × p_b|
        const V3<T> ab = vert(a) - vert(b);
        const V3<T> Nv = N;
        G = Nv.cross(ua) / D[a] + ub.cross(Nv) / D[b] - kappa * ab.cross(Nv);
        E[kKappa] = kappa;
      }
    } else {
      // x on the edge's line, outside the edge (on it, θ ≈ π, is "on the face" below): θ ≈ 0,
      // the term θN vanishes and D(θN) ≈ ∂(p_a×p_b)/(d_a d_b).
      N.setZero();
      G.setZero();
      E[kKappa] = 1 / (D[a] * D[b]);
    }
  }
  // On a face (½Σθ = π): its barycentric coordinates (areas of the sub-triangles at x).
  for (Eigen::Index f = 0; f < nf; ++f) {
    T h = 0;
    for (int k = 0; k < 3; ++k) h += EDGE[kStride * face_edge_(f, k) + kTheta];
    if (T(M_PI) - h / 2 >= T(kEpsAngle)) continue;
    std::fill(w, w + nv, 0.0);
    T bc[3], sum = 0;
    for (int k = 0; k < 3; ++k) {
      bc[k] = (vert(cage_.F(f, (k + 1) % 3)) - x).cross(vert(cage_.F(f, (k + 2) % 3)) - x).norm();
      sum += bc[k];
    }
    for (int k = 0; k < 3; ++k) w[cage_.F(f, k)] = static_cast<double>(bc[k] / sum);
    return kSpecial;
  }

  std::fill(WH, WH + nv, T(0));
  if (grad) std::fill(GH, GH + 3 * nv, T(0));
  T loss = 0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int id[3] = {cage_.F(f, 0), cage_.F(f, 1), cage_.F(f, 2)};
    const T* E[3];
    T theta[3];
    V3<T> N[3];
    for (int k = 0; k < 3; ++k) {
      E[k] = EDGE + kStride * face_edge_(f, k);
      theta[k] = E[k][kTheta];
      N[k] = T(face_sign_(f, k)) * Eigen::Map<const V3<T>>(E[k] + kN);
    }
    // det = u0 · (u1 × u2) = u0 · (sin θ_0 N_0).
    const T det = E[0][kSin] * Eigen::Map<const V3<T>>(U + 3 * id[0]).dot(N[0]);
    if (abs(det) <= T(kEpsPlane)) continue;  // in the face's plane, outside it: no contribution
    // A face seen nearly edge-on: m·N_k and den_k both shrink with det and their ratio loses
    // digits; its weights' absolute error is about ε θ² / (|det| d). Summed over faces and
    // compared with |Σŵ| (which cancellation between faces makes small far outside).
    const T tmax = std::max({theta[0], theta[1], theta[2]});
    loss += tmax * tmax / (abs(det) * std::min({D[id[0]], D[id[1]], D[id[2]]}));
    // Cosines between the edge normals (accurate where sqrt(1 − c²) is not).
    const T c01 = N[0].dot(N[1]), c12 = N[1].dot(N[2]), c20 = N[2].dot(N[0]);
    const T cc[3][3] = {{1, c01, c20}, {c01, 1, c12}, {c20, c12, 1}};
    T den[3], sum = 0;
    for (int k = 0; k < 3; ++k) {
      // ŵ_k = (m · N_k) / (d_k u_k·N_k), m = ½ Σ_j θ_j N_j, u_k · N_k = det / sin θ_k.
      const T mN = (theta[0] * cc[0][k] + theta[1] * cc[1][k] + theta[2] * cc[2][k]) / 2;
      den[k] = D[id[k]] * det / E[k][kSin];
      const T wk = mN / den[k];
      WH[id[k]] += wk;
      sum += wk;
    }
    if (!grad) continue;
    // ∇ŵ_k = (Dmᵀ N_k + (Σ_k ŵ_k) N_k) / den_k with Dm = ½ Σ_j (N_j g_jᵀ − κ_j [ab_j]×):
    // Dmᵀ N_k = ½ Σ_j (N_j·N_k) g_j + q × N_k, q = ½ Σ_j κ_j ab_j.
    V3<T> q = V3<T>::Zero();
    for (int j = 0; j < 3; ++j) q += (E[j][kKappa] / 2) * (vert(id[(j + 1) % 3]) - vert(id[(j + 2) % 3]));
    const Eigen::Map<const V3<T>> g0(E[0] + kG), g1(E[1] + kG), g2(E[2] + kG);
    for (int k = 0; k < 3; ++k) {
      const V3<T> dk = (cc[0][k] * g0 + cc[1][k] * g1 + cc[2][k] * g2) / 2 + q.cross(N[k]) + sum * N[k];
      Eigen::Map<V3<T>>(GH + 3 * id[k]) += dk / den[k];
    }
  }
  T total = 0, mass = 0;
  for (Eigen::Index i = 0; i < nv; ++i) total += WH[i], mass += abs(WH[i]);
  // Digits lost to edge-on faces and to cancellation between faces (Σ|ŵ| / |Σŵ|).
  if (std::is_same_v<T, double> && !(loss < T(kMaxLoss) * abs(total))) return kIllConditioned;
  for (Eigen::Index i = 0; i < nv; ++i) w[i] = static_cast<double>(WH[i] / total);
  if (grad) {
    V3<T> gt = V3<T>::Zero();
    for (Eigen::Index i = 0; i < nv; ++i) gt += Eigen::Map<const V3<T>>(GH + 3 * i);
    for (Eigen::Index i = 0; i < nv; ++i) {
      const V3<T> gi = (Eigen::Map<const V3<T>>(GH + 3 * i) - (WH[i] / total) * gt) / total;
      for (int a = 0; a < 3; ++a) grad[3 * i + a] = static_cast<double>(gi(a));
    }
  }
  // Σŵ = ∫ Σ_crossings ±1/r over directions: > 0 inside a closed outward cage, < 0 outside.
  omega = classify && total > 0 ? 1.0 : 0.0;
  return kDone;
}

double MvcEvaluator::evaluate(const Eigen::Vector3d& x, double* w, double* grad, Scratch& s, bool classify) const {
  double omega = 0;
  int r = run(x, w, grad, s.work, classify, omega);
  if (r == kIllConditioned) r = run(x, w, grad, s.work_ext, classify, omega);
  if (r == kDone) return classify ? omega : 0.0;
  if (grad) {
    // C⁰ point: central differences a little off it.
    const Eigen::Index nv = cage_.V.rows();
    const double h = 1e-7 * scale_;
    std::vector<double> wp(static_cast<std::size_t>(nv)), wm(static_cast<std::size_t>(nv));
    Scratch t;
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d xp = x, xm = x;
      xp(j) += h, xm(j) -= h;
      evaluate(xp, wp.data(), nullptr, t);
      evaluate(xm, wm.data(), nullptr, t);
      for (Eigen::Index i = 0; i < nv; ++i) grad[3 * i + j] = (wp[i] - wm[i]) / (2 * h);
    }
  }
  return classify ? 0.5 : 0.0;
}

WeightMatrix mean_value_coordinates(const Mesh& cage, const Eigen::Ref<const Eigen::MatrixX3d>& points) {
  const MvcEvaluator mvc(cage);
  WeightMatrix W(points.rows(), cage.V.rows());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, points.rows(), 64),
                    [&](const tbb::blocked_range<Eigen::Index>& r) {
                      MvcEvaluator::Scratch s;
                      for (Eigen::Index i = r.begin(); i != r.end(); ++i)
                        mvc.evaluate(points.row(i).transpose(), &W(i, 0), nullptr, s);
                    });
  return W;
}

Eigen::Matrix3d mvc_jacobian(const MvcEvaluator& mvc, const Eigen::MatrixX3d& target, const Eigen::Vector3d& x) {
  const Eigen::Index nv = mvc.vertices();
  std::vector<double> w(static_cast<std::size_t>(nv)), g(static_cast<std::size_t>(3 * nv));
  MvcEvaluator::Scratch s;
  mvc.evaluate(x, w.data(), g.data(), s);
  const Eigen::Map<const Eigen::Matrix<double, 3, Eigen::Dynamic>> G(g.data(), 3, nv);
  return target.transpose() * G.transpose();  // Σ_i t_i ∇w_iᵀ
}

}  // namespace sd
