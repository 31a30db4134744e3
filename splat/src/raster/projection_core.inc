// The geometric part of a Gaussian's projection ([3dgs-raster] preprocess steps 1-5), written
// once for GCC vector types of any lane count: the scalar reference path (projection.h) runs it
// with one lane, the fast path with the lanes of its instruction set (preprocess_kernel.inc).
// With -ffp-contract=off and only correctly rounded operations (+ − × ÷ √, floor/ceil, min/max
// as selects, fast_exp), every lane computes the very floats the one-lane version does, so both
// renderers see bit-identical projected values.
//
// Included inside an anonymous namespace of sd::detail, after raster_types.h and fast_exp.h,
// with VF/VI (float/int32 vectors of `Lanes` lanes) defined: internal linkage, so the copies
// compiled for different instruction sets can never be merged by the linker.

template <class VF>
__attribute__((always_inline)) inline VF vsqrt(VF x) {
#if defined(__AVX512F__)
  if constexpr (sizeof(VF) == 64) {
    __m512 y;
    std::memcpy(&y, &x, sizeof y);
    y = _mm512_maskz_sqrt_ps(__mmask16(0xFFFF), y);  // (_mm512_sqrt_ps trips GCC 12's -Wmaybe-uninitialized)
    std::memcpy(&x, &y, sizeof x);
    return x;
  } else
#endif
#if defined(__AVX__)
      if constexpr (sizeof(VF) == 32) {
    __m256 y;
    std::memcpy(&y, &x, sizeof y);
    y = _mm256_sqrt_ps(y);
    std::memcpy(&x, &y, sizeof x);
    return x;
  } else
#endif
      if constexpr (sizeof(VF) == 16) {
    __m128 y;
    std::memcpy(&y, &x, sizeof y);
    y = _mm_sqrt_ps(y);
    std::memcpy(&x, &y, sizeof x);
    return x;
  } else {
    VF r;
    for (std::size_t k = 0; k < sizeof(VF) / 4; ++k) r[k] = __builtin_sqrtf(x[k]);
    return r;
  }
}

// ceil for every finite float: below 2^23 in magnitude by truncation and a correction, above
// it the value is already an integer.
template <class VF, class VI>
__attribute__((always_inline)) inline VF vceil(VF x) {
  const VF big = VF{} + 8388608.0f;
  const VF ax = x < 0.0f ? -x : x;
  const VF t = __builtin_convertvector(__builtin_convertvector(ax < big ? x : VF{}, VI), VF);
  const VF c = t < x ? t + 1.0f : t;
  return ax < big ? c : x;
}

template <class VF>
__attribute__((always_inline)) inline VF vmax(VF a, VF b) {  // std::max(a, b)
  return a < b ? b : a;
}
template <class VF>
__attribute__((always_inline)) inline VF vmin(VF a, VF b) {  // std::min(a, b)
  return b < a ? b : a;
}
template <class VI>
__attribute__((always_inline)) inline VI imaxv(VI a, VI b) {
  return a < b ? b : a;
}
template <class VI>
__attribute__((always_inline)) inline VI iminv(VI a, VI b) {
  return b < a ? b : a;
}

template <class VI>
__attribute__((always_inline)) inline bool lane_any(VI m) {
  for (std::size_t k = 0; k < sizeof(VI) / 4; ++k)
    if (m[k]) return true;
  return false;
}

// Projects lanes i0 .. i0+Lanes−1 (all valid indices) and writes, for each lane, every Splat2D
// field but the colour r, g, b (left to the caller: the SH, see finish_splat in projection.h),
// the reference's tile rectangle (empty when the Gaussian is culled) and the key. With `tight`
// (and `cover`), also the narrowed rectangle and its tile bits (see TileCover in rasterizer.cpp),
// where they span one row, one column or 2×2 tiles (for larger ones the caller works them out).
template <class VF, class VI>
__attribute__((always_inline)) inline void project_lanes(const ProjectionInput& in, std::size_t i0, const View& v,
                                                         Splat2D* out, std::int32_t* rect, std::uint32_t* key,
                                                         std::int32_t* tight = nullptr,
                                                         std::uint64_t* cover = nullptr) {
  constexpr int L = static_cast<int>(sizeof(VF) / 4);
  VF px, py, pz, qw, qx, qy, qz, ls0, ls1, ls2, logit;
  for (int k = 0; k < L; ++k) {
    const std::size_t i = i0 + static_cast<std::size_t>(k);
    px[k] = in.means[3 * i], py[k] = in.means[3 * i + 1], pz[k] = in.means[3 * i + 2];
    qw[k] = in.rotations[4 * i], qx[k] = in.rotations[4 * i + 1];
    qy[k] = in.rotations[4 * i + 2], qz[k] = in.rotations[4 * i + 3];
    ls0[k] = in.log_scales[3 * i], ls1[k] = in.log_scales[3 * i + 1], ls2[k] = in.log_scales[3 * i + 2];
    logit[k] = in.opacity_logits[i];
  }
  const VF vx = v.R[0] * px + v.R[1] * py + v.R[2] * pz + v.t[0];
  const VF vy = v.R[3] * px + v.R[4] * py + v.R[5] * pz + v.t[1];
  const VF vz = v.R[6] * px + v.R[7] * py + v.R[8] * pz + v.t[2];
  VI ok = vz > in.near_plane;

  // 3D covariance Σ = R S Sᵀ Rᵀ from the normalized quaternion (w, x, y, z).
  const VF qn = 1.0f / vsqrt(qw * qw + qx * qx + qy * qy + qz * qz);
  qw *= qn, qx *= qn, qy *= qn, qz *= qn;
  const VF Rq[9] = {1.f - 2.f * (qy * qy + qz * qz), 2.f * (qx * qy - qw * qz),       2.f * (qx * qz + qw * qy),
                    2.f * (qx * qy + qw * qz),       1.f - 2.f * (qx * qx + qz * qz), 2.f * (qy * qz - qw * qx),
                    2.f * (qx * qz - qw * qy),       2.f * (qy * qz + qw * qx),       1.f - 2.f * (qx * qx + qy * qy)};
  const VF hi = VF{} + 88.0f;  // fast_exp's domain; exp(88) already squares to infinity
  const VF sc[3] = {fast_exp_v<VF, VI>(vmin(ls0, hi)), fast_exp_v<VF, VI>(vmin(ls1, hi)),
                    fast_exp_v<VF, VI>(vmin(ls2, hi))};
  VF M[9];  // R·S
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M[3 * r + c] = Rq[3 * r + c] * sc[c];
  VF S3[6];  // xx xy xz yy yz zz
  S3[0] = M[0] * M[0] + M[1] * M[1] + M[2] * M[2];
  S3[1] = M[0] * M[3] + M[1] * M[4] + M[2] * M[5];
  S3[2] = M[0] * M[6] + M[1] * M[7] + M[2] * M[8];
  S3[3] = M[3] * M[3] + M[4] * M[4] + M[5] * M[5];
  S3[4] = M[3] * M[6] + M[4] * M[7] + M[5] * M[8];
  S3[5] = M[6] * M[6] + M[7] * M[7] + M[8] * M[8];

  // EWA: J (with the clamped tx/tz, ty/tz) times the view rotation.
  const VF txtz = vmin(vmax(vx / vz, VF{} - v.tan_fovx_neg), VF{} + v.tan_fovx_pos);
  const VF tytz = vmin(vmax(vy / vz, VF{} - v.tan_fovy_neg), VF{} + v.tan_fovy_pos);
  const VF tx = txtz * vz, ty = tytz * vz;
  const VF j00 = v.fx / vz, j02 = -(v.fx * tx) / (vz * vz);
  const VF j11 = v.fy / vz, j12 = -(v.fy * ty) / (vz * vz);
  VF T[6];  // 2×3 = J·W
  for (int c = 0; c < 3; ++c) {
    T[c] = j00 * v.R[c] + j02 * v.R[6 + c];
    T[3 + c] = j11 * v.R[3 + c] + j12 * v.R[6 + c];
  }
  auto quad = [&](const VF* a, const VF* b) {  // aᵀ Σ b
    const VF s0 = S3[0] * b[0] + S3[1] * b[1] + S3[2] * b[2];
    const VF s1 = S3[1] * b[0] + S3[3] * b[1] + S3[4] * b[2];
    const VF s2 = S3[2] * b[0] + S3[4] * b[1] + S3[5] * b[2];
    return a[0] * s0 + a[1] * s1 + a[2] * s2;
  };
  VF a = quad(T, T), b = quad(T, T + 3), c = quad(T + 3, T + 3);
  const VF det_orig = a * c - b * b;
  a += 0.3f;
  c += 0.3f;
  const VF det = a * c - b * b;
  ok &= det != 0.0f;
  const VF e = fast_exp_v<VF, VI>(vmin(-logit, hi));
  VF opacity = 1.0f / (1.0f + e);  // sigmoid
  if (in.antialiased) opacity *= vsqrt(vmax(VF{} + 0.000025f, det_orig / det));
  ok &= opacity >= 1.0f / 255.0f;  // can never pass the α ≥ 1/255 test otherwise
  const VF det_inv = 1.0f / det;
  const VF ca = c * det_inv, cb = -b * det_inv, cc = a * det_inv;
  const VF mid = 0.5f * (a + c);
  const VF lambda1 = mid + vsqrt(vmax(VF{} + 0.1f, mid * mid - det));
  const VF lambda2 = mid - vsqrt(vmax(VF{} + 0.1f, mid * mid - det));
  const VF radius = vceil<VF, VI>(3.0f * vsqrt(vmax(lambda1, lambda2)));
  const VF mx = v.fx * vx / vz + v.cx;
  const VF my = v.fy * vy / vz + v.cy;
  // Tile rectangle exactly as the reference's getRect (int conversion truncates toward zero;
  // (m + r + kTile − 1) adds left to right in float, as the scalar expression does).
  const VI zero{}, tiles_x = zero + v.tiles_x, tiles_y = zero + v.tiles_y;
  const VF tile = VF{} + static_cast<float>(kTile);
  const VI x0 = iminv(tiles_x, imaxv(zero, __builtin_convertvector((mx - radius) / tile, VI)));
  const VI y0 = iminv(tiles_y, imaxv(zero, __builtin_convertvector((my - radius) / tile, VI)));
  const VI x1 = iminv(tiles_x, imaxv(zero, __builtin_convertvector((mx + radius + tile - 1.0f) / tile, VI)));
  const VI y1 = iminv(tiles_y, imaxv(zero, __builtin_convertvector((my + radius + tile - 1.0f) / tile, VI)));
  ok &= (x1 - x0) * (y1 - y0) != 0;

  // The region where o·exp(power) ≥ 1/255 (½ dᵀ conic d ≤ tau): its half-extents with a pixel of
  // margin, and tau with a relative margin for the rounding of power.
  const VF tau0 = fast_log_v<VF, VI>(255.0f * opacity);
  const VF tpos = vmax(tau0, VF{});
  const VF ex = vsqrt(2.0f * tpos * a) + 1.0f, ey = vsqrt(2.0f * tpos * c) + 1.0f;
  const VF tau = tpos * 1.0001f + 1e-6f;

  // For the fast path's binning (TileCover in rasterizer.cpp): the rectangle narrowed to the
  // tiles the region's bounding box reaches and, when that is 2×2 tiles, which of the four the
  // ellipse reaches (larger rectangles are left to the caller).
  VI tx0{}, ty0{}, tx1{}, ty1{};
  VI quad_mask{};
  if (tight) {
    const VF lo = VF{} - 1.0f, hx = VF{} + static_cast<float>(v.tiles_x + 1),
             hy = VF{} + static_cast<float>(v.tiles_y + 1);
    auto tile_of = [&](VF p, VF h) {  // floor(p / kTile), clamped to [−1, tiles + 1]
      const VF f = vmin(vmax(p * (1.0f / kTile), lo), h);
      const VF t = __builtin_convertvector(__builtin_convertvector(f, VI), VF);
      return __builtin_convertvector(t > f ? t - 1.0f : t, VI);
    };
    tx0 = imaxv(x0, tile_of(mx - ex, hx));
    ty0 = imaxv(y0, tile_of(my - ey, hy));
    tx1 = iminv(x1, tile_of(mx + ex, hx) + 1);
    ty1 = iminv(y1, tile_of(my + ey, hy) + 1);
    const VI is_quad = ((tx1 - tx0) == 2) & ((ty1 - ty0) == 2);
    if (lane_any(is_quad)) {
      const VF kx = -cb / cc, ky = -cb / ca, lim = 2.0f * tau * 1.001f + 1e-4f;
      const VF W = VF{} + static_cast<float>(v.W), H = VF{} + static_cast<float>(v.H);
      auto touches = [&](VI tx, VI ty) {  // as TileCover::touches
        const VF fx = __builtin_convertvector(tx, VF) * static_cast<float>(kTile);
        const VF fy = __builtin_convertvector(ty, VF) * static_cast<float>(kTile);
        const VF X0 = fx - mx, Y0 = fy - my;
        const VF X1 = vmin(W, fx + static_cast<float>(kTile)) - 1.0f - mx;
        const VF Y1 = vmin(H, fy + static_cast<float>(kTile)) - 1.0f - my;
        const VI inside = (X0 <= 0.0f) & (X1 >= 0.0f) & (Y0 <= 0.0f) & (Y1 >= 0.0f);
        auto q = [&](VF dx, VF dy) { return ca * dx * dx + 2.0f * cb * dx * dy + cc * dy * dy; };
        auto on_x = [&](VF dx) { return q(dx, vmin(vmax(kx * dx, Y0), Y1)); };
        auto on_y = [&](VF dy) { return q(vmin(vmax(ky * dy, X0), X1), dy); };
        const VF qmin = vmin(vmin(on_x(X0), on_x(X1)), vmin(on_y(Y0), on_y(Y1)));
        return inside | (qmin <= lim);
      };
      quad_mask = (touches(tx0, ty0) & 1) | (touches(tx0 + 1, ty0) & 2) | (touches(tx0, ty0 + 1) & 4) |
                  (touches(tx0 + 1, ty0 + 1) & 8);
      quad_mask = is_quad ? quad_mask : VI{} - 1;  // −1: not a 2×2 rectangle
    } else {
      quad_mask = VI{} - 1;
    }
  }

  for (int k = 0; k < L; ++k) {
    Splat2D& s = out[k];
    std::int32_t* rc = rect + 4 * k;
    if (!ok[k]) {
      rc[0] = rc[1] = rc[2] = rc[3] = 0;
      continue;
    }
    s.mx = mx[k], s.my = my[k], s.ca = ca[k], s.cb = cb[k], s.cc = cc[k];
    s.opacity = opacity[k], s.z = vz[k], s.ex = ex[k], s.ey = ey[k], s.tau = tau[k];
    rc[0] = x0[k], rc[1] = y0[k], rc[2] = x1[k], rc[3] = y1[k];
    std::memcpy(&key[k], &s.z, sizeof(float));
    if (tight) {
      std::int32_t* tr = tight + 4 * k;
      tr[0] = tx0[k], tr[1] = ty0[k], tr[2] = tx1[k], tr[3] = ty1[k];
      const int w = tr[2] - tr[0], h = tr[3] - tr[1];
      if (w <= 0 || h <= 0)
        cover[k] = 0;
      else if (quad_mask[k] >= 0)
        cover[k] = static_cast<std::uint64_t>(quad_mask[k]);
      else if (w == 1 || h == 1)  // a row or column of tiles: the region reaches each
        cover[k] = w * h >= 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << (w * h)) - 1;
    }
  }
}
