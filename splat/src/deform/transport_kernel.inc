// The batched transport kernel: sixteen Gaussians at a time moved by their local affine maps, the
// formulas of transport_gaussian's scalar path (transport.cpp), lane by lane in vector registers,
// in float: the batch is bound by the latency of its divisions and square roots, and sixteen float
// lanes move twice the Gaussians of eight double ones for the same latency (a Gaussian is stored
// in float; the result is within a couple of float steps of the double path's). Included by
// transport_sse2.cpp, transport_avx2.cpp and transport_avx512.cpp, each compiled for its
// instruction set (-ffp-contract=off as everywhere, so every variant rounds the same way and gives
// the same results to the bit) and defining SD_TRANSPORT_NAME.
//
// Per lane: R from the quaternion; the polar rotation P of J by scaled Newton steps (until the
// lane converges, at most eight); M = J R S over a power of two, refactored by one-sided Jacobi
// rotations warm-started at W = P R (Σ' = M Mᵀ = U diag(σ²) Uᵀ), until its rows are orthogonal (at
// most four sweeps); the new axes matched to the old ones; the quaternion of U; the SH bands
// turned by P (band 1 in closed form, bands 2–3 through the colour at seven directions, the same
// operators as sh_rotation). A lane whose J is a reflection or (nearly) singular, whose scales are
// out of float's comfortable range, or whose iterations did not converge, is left to the scalar
// path (ok = 0).
#include "transport_kernel.h"

namespace sd::detail {
namespace {

constexpr int W = kTransportLanes;
typedef float vd __attribute__((vector_size(4 * W)));
typedef int vm __attribute__((vector_size(4 * W)));

// Rows of B count as orthogonal (no more Jacobi rotations) when |bp·bq| ≤ this × |bp| |bq|: the
// axes are then within ~2e-6 rad of Σ' = J Σ Jᵀ's eigenvectors and the singular values within
// ~1e-12 relative (a few float roundings of the rotations themselves).
constexpr float kOrthogonal = 2e-6f;
// The polar iteration stops at ‖ΔX‖² below this (ΔX ≤ 1e-5 of the largest entry of J): Newton's
// quadratic convergence puts X within float rounding of the polar factor (it turns the SH bands
// and warm-starts the Jacobi rotations, which any rotation near U does).
constexpr float kPolarConverged = 1e-10f;

inline vd all(float x) { return vd{} + x; }
inline vd vsqrt(vd a) {
  vd r;
  for (int l = 0; l < W; ++l) r[l] = __builtin_sqrtf(a[l]);
  return r;
}
inline vd vabs(vd a) { return a < 0 ? -a : a; }
inline vd vmax(vd a, vd b) { return a > b ? a : b; }

// eˣ for |x| ≤ 80 and ln x for normal x > 0 in vector registers, within a few float roundings
// (Taylor and atanh series on reduced arguments; IEEE operations only, so every instruction set
// gives the same bits).
constexpr float kLn2Hi = 0x1.62e4p-1f, kLn2Lo = 0x1.7f7d1cp-20f;  // ln 2 = hi + lo, hi·k exact for |k| < 2⁸
constexpr float kRound = 0x1.8p23f;                               // x + kRound − kRound rounds x
inline vd vexp(vd x) {
  const vd k = (x * 1.44269504f + kRound) - kRound;  // the nearest integer to x / ln 2
  const vd r = (x - k * kLn2Hi) - k * kLn2Lo;        // |r| ≤ ln 2 / 2 (+ rounding)
  vd p = all(1.0f / 40320);                          // 1/8!: |r⁹/9!| < 1e-9
  constexpr float kInvFact[8] = {1.0f / 5040, 1.0f / 720, 1.0f / 120, 1.0f / 24, 1.0f / 6, 0.5f, 1.0f, 1.0f};
  for (const float c : kInvFact) p = p * r + c;
  // 2^k: k + 127 in the exponent field (the low bits of k + 127 + kRound, shifted up).
  const vm two_k = (vm)(k + (kRound + 127)) << 23;
  return p * (vd)two_k;
}
// ln x = e ln 2 + ln m, x = 2^e m, m ∈ [√½, √2); e is returned apart (an exact integer).
inline vd vlog_mantissa(vd x, vd& e) {
  const vm bits = (vm)x;
  const vd e0 = (vd)(((bits >> 23) & 0xFF) | 0x4B000000) - (0x1p23f + 127);
  vd m = (vd)((bits & 0x007FFFFF) | 0x3F800000);
  const vm high = m > 1.41421356f;
  m = high ? m * 0.5f : m;
  e = high ? e0 + 1 : e0;
  // ln m = 2 atanh f = 2 (f + f³/3 + … + f⁹/9), f = (m − 1)/(m + 1), |f| ≤ 0.172: |2f¹¹/11| < 1e-9.
  const vd f = (m - 1) / (m + 1), f2 = f * f;
  vd q = all(1.0f / 9);
  constexpr float kOdd[4] = {1.0f / 7, 1.0f / 5, 1.0f / 3, 1.0f};
  for (const float c : kOdd) q = q * f2 + c;
  return 2 * f * q;
}

struct M3 {
  vd m[3][3];
};
inline M3 mul(const M3& a, const M3& b) {
  M3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[i][0] * b.m[0][j] + a.m[i][1] * b.m[1][j] + a.m[i][2] * b.m[2][j];
  return r;
}
// aᵀ b
inline M3 mul_tn(const M3& a, const M3& b) {
  M3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[0][i] * b.m[0][j] + a.m[1][i] * b.m[1][j] + a.m[2][i] * b.m[2][j];
  return r;
}
// a bᵀ
inline M3 mul_nt(const M3& a, const M3& b) {
  M3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[i][j] = a.m[i][0] * b.m[j][0] + a.m[i][1] * b.m[j][1] + a.m[i][2] * b.m[j][2];
  return r;
}

}  // namespace

void SD_TRANSPORT_NAME(TransportLanes& t, const ShBandTables& tab) {
  const int n = t.n;
  vm bad = vm{};  // lanes for the scalar path
  // Inputs; unused lanes repeat lane 0 (their results are not stored).
  vd q[4], ls[3];
  M3 J;
  for (int l = 0; l < W; ++l) {
    const int s = l < n ? l : 0;
    for (int k = 0; k < 4; ++k) q[k][l] = t.rotation_in[s][k];
    for (int k = 0; k < 3; ++k) ls[k][l] = t.log_scale_in[s][k];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) J.m[r][c][l] = static_cast<float>(t.J[3 * r + c][s]);
  }
  {  // the old rotation, normalized
    const vd norm = vsqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    bad |= !(norm > 0);
    const vd safe = norm > 0 ? norm : all(1);
    for (int k = 0; k < 4; ++k) q[k] = q[k] / safe;
  }
  M3 R;
  {
    const vd w = q[0], x = q[1], y = q[2], z = q[3];
    const vd tx = 2 * x, ty = 2 * y, tz = 2 * z, twx = tx * w, twy = ty * w, twz = tz * w, txx = tx * x, txy = ty * x,
             txz = tz * x, tyy = ty * y, tyz = tz * y, tzz = tz * z;
    R.m[0][0] = 1 - (tyy + tzz), R.m[0][1] = txy - twz, R.m[0][2] = txz + twy;
    R.m[1][0] = txy + twz, R.m[1][1] = 1 - (txx + tzz), R.m[1][2] = tyz - twx;
    R.m[2][0] = txz - twy, R.m[2][1] = tyz + twx, R.m[2][2] = 1 - (txx + tyy);
  }
  vd s[3];
  for (int k = 0; k < 3; ++k) {
    bad |= !(vabs(ls[k]) <= 80);  // far outside any scene's scales (or not finite): the scalar path
    s[k] = vexp(vabs(ls[k]) <= 80 ? ls[k] : all(0));
  }

  // The polar rotation P of J: X ← (γX + X⁻ᵀ/γ)/2, γ = (‖X⁻¹‖/‖X‖)^½, from J over its largest entry.
  M3 P;
  {
    vd scale = all(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) scale = vmax(scale, vabs(J.m[r][c]));
    bad |= !(scale > 0);
    bad |= !(scale < 1e30f);
    const vd inv_scale = 1 / (scale > 0 ? scale : all(1));
    M3 X;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) X.m[r][c] = J.m[r][c] * inv_scale;
    // Each lane stops at its own convergence (its X then kept as it is), the loop when every lane
    // has: a lane's result does not depend on the others in its batch.
    vm done = vm{};
    for (int l = n; l < W; ++l) done[l] = -1;
    for (int step = 0; step < 8; ++step) {
      // Columns' cross products: the cofactor matrix's columns.
      vd C[3][3];  // C[k][row]: column k
      for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, b = (k + 2) % 3;
        C[k][0] = X.m[1][a] * X.m[2][b] - X.m[2][a] * X.m[1][b];
        C[k][1] = X.m[2][a] * X.m[0][b] - X.m[0][a] * X.m[2][b];
        C[k][2] = X.m[0][a] * X.m[1][b] - X.m[1][a] * X.m[0][b];
      }
      const vd det = X.m[0][0] * C[0][0] + X.m[1][0] * C[0][1] + X.m[2][0] * C[0][2];
      bad |= ~done & !(det > 1e-6f);
      const vd safe_det = det > 1e-6f ? det : all(1);
      // X⁻ᵀ = Cᵀ/det, so γ⁴ = ‖X⁻¹‖²/‖X‖² = ‖C‖²/(det² ‖X‖²) and X⁻ᵀ/γ = Cᵀ/(det γ): two
      // square roots and two divisions a step.
      vd xx = all(0), cc = all(0);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) xx += X.m[r][c] * X.m[r][c], cc += C[c][r] * C[c][r];
      const vd gamma2 = vsqrt(cc * xx) / (xx * safe_det);
      const vd gamma = vsqrt(gamma2);
      const vd inv = 1 / (safe_det * gamma);
      vd change = all(0);
      M3 next;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          next.m[r][c] = 0.5 * (gamma * X.m[r][c] + C[c][r] * inv);
          change += (next.m[r][c] - X.m[r][c]) * (next.m[r][c] - X.m[r][c]);
        }
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) X.m[r][c] = done ? X.m[r][c] : next.m[r][c];
      done |= (change < kPolarConverged) | bad;
      bool all_done = true;
      for (int l = 0; l < W; ++l) all_done = all_done && done[l];
      if (all_done) break;
    }
    bad |= ~done;
    P = X;
  }

  // M = J R S = W B, W = P R: one-sided Jacobi rotations Q on B's rows until they are orthogonal.
  const M3 JR = mul(J, R);
  const M3 Wm = mul(P, R);
  M3 B, Q;
  vd scale_exponent;  // M was divided by 2^scale_exponent
  {
    M3 Mm;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Mm.m[r][c] = JR.m[r][c] * s[c];
    // M over the power of two at or below its largest entry (exact; it comes back in the
    // logarithm of the scales): the rotations square B's entries twice (δ², u²), which float
    // holds near 1. Non-finite or absurd scales, and axes 10¹² thinner than the widest (floored
    // anyway), take the scalar path.
    vd big = all(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) big = vmax(big, vabs(Mm.m[r][c]));
    const vm sane = (big >= 1e-30f) & (big <= 1e30f);
    bad |= ~sane;
    const vm ebits = (vm)(sane ? big : all(1)) & 0x7F800000;  // 2^E
    const vd down = (vd)(0x7F000000 - ebits);                 // 2^−E
    scale_exponent = __builtin_convertvector((ebits >> 23) - 127, vd);
    for (int c = 0; c < 3; ++c) {
      vd col = all(0);
      for (int r = 0; r < 3; ++r) Mm.m[r][c] = Mm.m[r][c] * down, col += Mm.m[r][c] * Mm.m[r][c];
      bad |= !(col >= 1e-24f);
    }
    B = mul_tn(Wm, Mm);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Q.m[r][c] = all(r == c ? 1.0 : 0.0);
  }
  // Sweeps until no lane would turn (a lane whose rows are orthogonal after a sweep is done: the
  // next sweep would leave it as it is, so its result does not depend on the others in its
  // batch), at most four.
  {
    vm done = bad;
    for (int l = n; l < W; ++l) done[l] = -1;
    auto orthogonal = [&](int p, int r) {
      const vd alpha = B.m[p][0] * B.m[p][0] + B.m[p][1] * B.m[p][1] + B.m[p][2] * B.m[p][2];
      const vd beta = B.m[r][0] * B.m[r][0] + B.m[r][1] * B.m[r][1] + B.m[r][2] * B.m[r][2];
      const vd gamma = B.m[p][0] * B.m[r][0] + B.m[p][1] * B.m[r][1] + B.m[p][2] * B.m[r][2];
      return (vm) !(gamma * gamma > (kOrthogonal * kOrthogonal) * (alpha * beta));
    };
    for (int sweep = 0; sweep < 4; ++sweep) {
      for (int p = 0; p < 2; ++p)
        for (int r = p + 1; r < 3; ++r) {
          const vd alpha = B.m[p][0] * B.m[p][0] + B.m[p][1] * B.m[p][1] + B.m[p][2] * B.m[p][2];
          const vd beta = B.m[r][0] * B.m[r][0] + B.m[r][1] * B.m[r][1] + B.m[r][2] * B.m[r][2];
          const vd gamma = B.m[p][0] * B.m[r][0] + B.m[p][1] * B.m[r][1] + B.m[p][2] * B.m[r][2];
          const vm turn = ~done & (gamma * gamma > (kOrthogonal * kOrthogonal) * (alpha * beta));
          // The rotation zeroing bp·bq: t = tan θ = sign(δ) τ/(|δ| + √(δ² + τ²)), δ = β − α,
          // τ = 2γ; c = 1/√(1 + t²) = u/√(u² + τ²), s = c t, u = |δ| + √(δ² + τ²).
          const vd delta = beta - alpha, tau = 2 * gamma;
          const vd u = vabs(delta) + vsqrt(delta * delta + tau * tau);
          const vd w = vsqrt(u * u + tau * tau);
          const vd inv = 1 / (turn ? w : all(1));
          const vd c = turn ? u * inv : all(1);
          const vd sn = turn ? (delta >= 0 ? tau : -tau) * inv : all(0);
          for (int k = 0; k < 3; ++k) {
            const vd bp = B.m[p][k], bq = B.m[r][k], qp = Q.m[p][k], qq = Q.m[r][k];
            B.m[p][k] = c * bp - sn * bq, B.m[r][k] = sn * bp + c * bq;
            Q.m[p][k] = c * qp - sn * qq, Q.m[r][k] = sn * qp + c * qq;
          }
        }
      done |= orthogonal(0, 1) & orthogonal(0, 2) & orthogonal(1, 2);
      bool all_done = true;
      for (int l = 0; l < W; ++l) all_done = all_done && done[l];
      if (all_done) break;
    }
    bad |= ~done;
  }
  vd sigma0[3];
  for (int k = 0; k < 3; ++k) sigma0[k] = vsqrt(B.m[k][0] * B.m[k][0] + B.m[k][1] * B.m[k][1] + B.m[k][2] * B.m[k][2]);
  const M3 U0 = mul_nt(Wm, Q);  // U0 = W Qᵀ

  // Each new axis takes the slot of the old axis it came from (the best-aligned permutation) and
  // its orientation.
  vd JRn[3][3];  // JRn[k]: column k of J R, normalized
  for (int k = 0; k < 3; ++k) {
    const vd len = vsqrt(JR.m[0][k] * JR.m[0][k] + JR.m[1][k] * JR.m[1][k] + JR.m[2][k] * JR.m[2][k]);
    const vd inv = 1 / (len > 0 ? len : all(1));
    bad |= !(len > 0);
    for (int r = 0; r < 3; ++r) JRn[k][r] = JR.m[r][k] * inv;
  }
  vd align[3][3];  // |U0.col(a) · JRn.col(k)|
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < 3; ++k)
      align[a][k] = vabs(U0.m[0][a] * JRn[k][0] + U0.m[1][a] * JRn[k][1] + U0.m[2][a] * JRn[k][2]);
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  vd best_score = all(-1);
  vm pick[3] = {vm{} + 0, vm{} + 1, vm{} + 2};
  for (int p = 0; p < 6; ++p) {
    const vd score = align[kPerm[p][0]][0] + align[kPerm[p][1]][1] + align[kPerm[p][2]][2];
    const vm better = score > best_score;
    best_score = better ? score : best_score;
    for (int k = 0; k < 3; ++k) pick[k] = better ? vm{} + kPerm[p][k] : pick[k];
  }
  M3 U;
  vd sigma[3];
  for (int k = 0; k < 3; ++k) {
    const vm is0 = pick[k] == 0, is1 = pick[k] == 1;
    for (int r = 0; r < 3; ++r) U.m[r][k] = is0 ? U0.m[r][0] : is1 ? U0.m[r][1] : U0.m[r][2];
    sigma[k] = is0 ? sigma0[0] : is1 ? sigma0[1] : sigma0[2];
    const vd d = U.m[0][k] * JR.m[0][k] + U.m[1][k] * JR.m[1][k] + U.m[2][k] * JR.m[2][k];
    for (int r = 0; r < 3; ++r) U.m[r][k] = d < 0 ? -U.m[r][k] : U.m[r][k];
  }
  {
    const vd det = U.m[0][0] * (U.m[1][1] * U.m[2][2] - U.m[2][1] * U.m[1][2]) -
                   U.m[1][0] * (U.m[0][1] * U.m[2][2] - U.m[2][1] * U.m[0][2]) +
                   U.m[2][0] * (U.m[0][1] * U.m[1][2] - U.m[1][1] * U.m[0][2]);
    bad |= !(det > 0);  // a mirror: the scalar path flips the weakest axis
  }

  // The quaternion of U (the trace, or the largest diagonal entry, as Eigen's conversion), normalized,
  // in the old quaternion's hemisphere.
  vd qn[4];  // w, x, y, z
  {
    const vd tr = U.m[0][0] + U.m[1][1] + U.m[2][2];
    vd cand[4][4];  // case c: w, x, y, z
    {
      const vd r = vsqrt(vmax(tr + 1, all(0))), h = 0.5 / (r > 0 ? r : all(1));
      cand[0][0] = 0.5 * r;
      cand[0][1] = (U.m[2][1] - U.m[1][2]) * h;
      cand[0][2] = (U.m[0][2] - U.m[2][0]) * h;
      cand[0][3] = (U.m[1][0] - U.m[0][1]) * h;
    }
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3, k = (j + 1) % 3;
      const vd r = vsqrt(vmax(U.m[i][i] - U.m[j][j] - U.m[k][k] + 1, all(0))), h = 0.5 / (r > 0 ? r : all(1));
      cand[1 + i][1 + i] = 0.5 * r;
      cand[1 + i][0] = (U.m[k][j] - U.m[j][k]) * h;
      cand[1 + i][1 + j] = (U.m[j][i] + U.m[i][j]) * h;
      cand[1 + i][1 + k] = (U.m[k][i] + U.m[i][k]) * h;
    }
    const vm by_trace = tr > 0;
    const vm i1 = U.m[1][1] > U.m[0][0];
    const vd dii = i1 ? U.m[1][1] : U.m[0][0];
    const vm i2 = U.m[2][2] > dii;
    for (int c = 0; c < 4; ++c) qn[c] = by_trace ? cand[0][c] : i2 ? cand[3][c] : i1 ? cand[2][c] : cand[1][c];
    const vd norm = vsqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3]);
    const vd safe = norm > 0 ? norm : all(1);
    for (int c = 0; c < 4; ++c) qn[c] = qn[c] / safe;
    const vd side = qn[1] * q[1] + qn[2] * q[2] + qn[3] * q[3] + qn[0] * q[0];
    for (int c = 0; c < 4; ++c) qn[c] = side < 0 ? -qn[c] : qn[c];
  }
  const vd floor = vmax(vmax(vmax(sigma[0], sigma[1]), sigma[2]), all(1e-30f)) * 1e-12f;

  // SH: band 1 is P turned through the basis' axis permutation; bands 2 and 3 from the old colour
  // at the directions Pᵀ d_k, y_k = Y(Pᵀ d_k) · c, then c' = p · y.
  const int degree = t.sh_degree;
  const int coeffs = (degree + 1) * (degree + 1);
  vd sh[16][3];
  if (degree > 0)
    for (int l = 0; l < W; ++l) {
      const int src = l < n ? l : 0;
      for (int k = 1; k < coeffs; ++k)
        for (int c = 0; c < 3; ++c) sh[k][c][l] = t.sh_in[src][3 * k + c];
    }
  if (degree > 0) {
    static constexpr int kAxis[3] = {1, 2, 0};
    static constexpr float kSign[3] = {-1, 1, -1};
    for (int c = 0; c < 3; ++c) {
      const vd v0 = sh[1][c], v1 = sh[2][c], v2 = sh[3][c];
      for (int a = 0; a < 3; ++a) {
        const float sa = kSign[a];
        const vd row0 = sa * kSign[0] * P.m[kAxis[a]][kAxis[0]], row1 = sa * kSign[1] * P.m[kAxis[a]][kAxis[1]],
                 row2 = sa * kSign[2] * P.m[kAxis[a]][kAxis[2]];
        sh[1 + a][c] = row0 * v0 + row1 * v1 + row2 * v2;
      }
    }
  }
  if (degree > 1) {
    vd b2[7][5], b3[7][7];
    for (int k = 0; k < 7; ++k) {
      const float dx = static_cast<float>(tab.dirs[k][0]), dy = static_cast<float>(tab.dirs[k][1]),
                  dz = static_cast<float>(tab.dirs[k][2]);
      const vd x = P.m[0][0] * dx + P.m[1][0] * dy + P.m[2][0] * dz;  // Pᵀ d
      const vd y = P.m[0][1] * dx + P.m[1][1] * dy + P.m[2][1] * dz;
      const vd z = P.m[0][2] * dx + P.m[1][2] * dy + P.m[2][2] * dz;
      const vd xx = x * x, yy = y * y, zz = z * z;
      b2[k][0] = static_cast<float>(tab.c2[0]) * x * y;
      b2[k][1] = static_cast<float>(tab.c2[1]) * y * z;
      b2[k][2] = static_cast<float>(tab.c2[2]) * (2 * zz - xx - yy);
      b2[k][3] = static_cast<float>(tab.c2[3]) * x * z;
      b2[k][4] = static_cast<float>(tab.c2[4]) * (xx - yy);
      if (degree > 2) {
        b3[k][0] = static_cast<float>(tab.c3[0]) * y * (3 * xx - yy);
        b3[k][1] = static_cast<float>(tab.c3[1]) * x * y * z;
        b3[k][2] = static_cast<float>(tab.c3[2]) * y * (4 * zz - xx - yy);
        b3[k][3] = static_cast<float>(tab.c3[3]) * z * (2 * zz - 3 * xx - 3 * yy);
        b3[k][4] = static_cast<float>(tab.c3[4]) * x * (4 * zz - xx - yy);
        b3[k][5] = static_cast<float>(tab.c3[5]) * z * (xx - yy);
        b3[k][6] = static_cast<float>(tab.c3[6]) * x * (xx - 3 * yy);
      }
    }
    for (int c = 0; c < 3; ++c) {
      vd y2[7];
      for (int k = 0; k < 7; ++k)
        y2[k] =
            b2[k][0] * sh[4][c] + b2[k][1] * sh[5][c] + b2[k][2] * sh[6][c] + b2[k][3] * sh[7][c] + b2[k][4] * sh[8][c];
      for (int m = 0; m < 5; ++m) {
        vd acc = all(0);
        for (int k = 0; k < 7; ++k) acc += static_cast<float>(tab.p2[m][k]) * y2[k];
        sh[4 + m][c] = acc;
      }
      if (degree > 2) {
        vd y3[7];
        for (int k = 0; k < 7; ++k) {
          vd acc = all(0);
          for (int m = 0; m < 7; ++m) acc += b3[k][m] * sh[9 + m][c];
          y3[k] = acc;
        }
        for (int m = 0; m < 7; ++m) {
          vd acc = all(0);
          for (int k = 0; k < 7; ++k) acc += static_cast<float>(tab.p3[m][k]) * y3[k];
          sh[9 + m][c] = acc;
        }
      }
    }
  }

  vd log_sigma[3];
  for (int k = 0; k < 3; ++k) {
    const vd v = sigma[k] > floor ? sigma[k] : floor;  // of M over 2^scale_exponent: within [1e-12, 4]
    vd e;
    const vd ln_m = vlog_mantissa(v, e);
    const vd exponent = e + scale_exponent;  // an integer, |·| < 256
    log_sigma[k] = exponent * kLn2Hi + (exponent * kLn2Lo + ln_m);
  }

  // Store the lanes that went through.
  for (int l = 0; l < n; ++l) {
    t.ok[l] = bad[l] == 0;
    if (bad[l]) continue;
    for (int k = 0; k < 3; ++k) t.mean[l][k] = static_cast<float>(t.mu[k][l]);
    for (int k = 0; k < 4; ++k) t.rotation[l][k] = static_cast<float>(qn[k][l]);
    for (int k = 0; k < 3; ++k) t.log_scale[l][k] = static_cast<float>(log_sigma[k][l]);
    for (int k = 1; k < coeffs; ++k)
      for (int c = 0; c < 3; ++c) t.sh[l][3 * k + c] = static_cast<float>(sh[k][c][l]);
  }
}

}  // namespace sd::detail
