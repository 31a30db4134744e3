#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/hash_grid.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <type_traits>

namespace sd {

namespace {
int thread_count(int requested, std::size_t n) {
  int t = requested > 0 ? requested : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const std::size_t useful = std::max<std::size_t>(1, n / 256);
  return static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(t), useful));
}

// Runs body(first, last, part) over `parts` fixed contiguous ranges of [0, n), part 0 on this thread.
template <class F>
void parallel_ranges(std::size_t n, int parts, const F& body) {
  std::vector<std::thread> pool;
  const std::size_t step = (n + static_cast<std::size_t>(parts) - 1) / static_cast<std::size_t>(parts);
  for (int p = 1; p < parts; ++p) {
    const std::size_t a = std::min(n, step * static_cast<std::size_t>(p)), b = std::min(n, a + step);
    pool.emplace_back([&body, a, b, p] { body(a, b, p); });
  }
  body(0, std::min(n, step), 0);
  for (auto& t : pool) t.join();
}
}  // namespace

std::vector<HashGrid::Level> HashGrid::layout(const HashGridConfig& c, std::size_t& entries) {
  if (c.levels < 1 || c.levels > 32)
    throw InvalidInput("hash grid: levels must be in 1..32, not " + std::to_string(c.levels));
  if (c.features < 1 || c.features > 8)
    throw InvalidInput("hash grid: features must be in 1..8, not " + std::to_string(c.features));
  if (c.log2_table < 4 || c.log2_table > 24)
    throw InvalidInput("hash grid: log2 table size must be in 4..24, not " + std::to_string(c.log2_table));
  if (c.base_resolution < 1 || c.max_resolution < c.base_resolution)
    throw InvalidInput("hash grid: resolutions must satisfy 1 <= N_min <= N_max");
  const std::uint32_t T = 1u << c.log2_table;
  const double b =
      c.levels > 1
          ? std::exp((std::log(double(c.max_resolution)) - std::log(double(c.base_resolution))) / (c.levels - 1))
          : 1.0;
  std::vector<Level> levels;
  entries = 0;
  for (int l = 0; l < c.levels; ++l) {
    Level lv;
    lv.scale = c.base_resolution * std::pow(b, l) - 1.0;
    // N_min·b^(L−1) is N_max up to rounding; snap near-integers so the finest level is N_max wide.
    if (std::abs(lv.scale - std::round(lv.scale)) < 1e-9 * (1 + lv.scale)) lv.scale = std::round(lv.scale);
    lv.resolution = static_cast<std::uint32_t>(std::ceil(lv.scale)) + 1;
    const double cells = std::pow(double(lv.resolution), 3.0);
    std::uint64_t dense = cells > 4e9 ? std::uint64_t(1) << 32 : static_cast<std::uint64_t>(cells);
    dense = (dense + 7) / 8 * 8;
    lv.size = static_cast<std::uint32_t>(std::min<std::uint64_t>(dense, T));
    lv.dense = cells <= double(lv.size);
    lv.offset = entries;
    entries += lv.size;
    levels.push_back(lv);
  }
  return levels;
}

std::size_t HashGrid::parameter_count(const HashGridConfig& c) {
  std::size_t entries = 0;
  layout(c, entries);
  return entries * static_cast<std::size_t>(c.features);
}

HashGrid::HashGrid(const HashGridConfig& c, std::uint64_t seed) : config_(c) {
  levels_ = layout(c, entries_);
  params_.resize(entries_ * static_cast<std::size_t>(c.features));
  Rng rng(seed);
  for (float& p : params_) p = static_cast<float>(rng.uniform(-1e-4, 1e-4));
}

std::uint32_t HashGrid::index(int level, const std::array<std::uint32_t, 3>& c) const {
  const Level& lv = levels_[static_cast<std::size_t>(level)];
  // i mod size, without a division per corner: hashed levels are T = 2^log2_table entries (a mask),
  // dense ones hold every cell, so only the far corner of a point on the upper face wraps.
  if (lv.dense) {
    const std::uint32_t i = c[0] + c[1] * lv.resolution + c[2] * lv.resolution * lv.resolution;
    return i < lv.size ? i : i % lv.size;
  }
  return ((c[0] * kPrimes[0]) ^ (c[1] * kPrimes[1]) ^ (c[2] * kPrimes[2])) & (lv.size - 1);
}

namespace {
// One level's constants, in the types the inner loops use.
struct LevelView {
  float scale;
  std::uint32_t res, res2, size;
  std::uint32_t offset;  // first entry of the level
  bool dense;
  LevelView(const HashGrid::Level& lv)
      : scale(static_cast<float>(lv.scale)),
        res(lv.resolution),
        res2(lv.resolution * lv.resolution),
        size(lv.size),
        offset(static_cast<std::uint32_t>(lv.offset)),
        dense(lv.dense) {}
};

// Corner indices (absolute entries) and trilinear weights of point x at one level; corner k is
// offset by (k & 1, k >> 1 & 1, k >> 2 & 1). The same arithmetic as HashGrid::index, unrolled.
inline void corners(const LevelView& lv, const float* x, std::uint32_t idx[8], float w[8]) {
  float lo[3], hi[3];
  std::uint32_t b[3];
  for (int a = 0; a < 3; ++a) {
    const float xa = std::clamp(x[a], 0.0f, 1.0f);
    const float pos = xa * lv.scale + 0.5f;
    const float fl = std::floor(pos);
    hi[a] = pos - fl, lo[a] = 1 - hi[a];
    b[a] = static_cast<std::uint32_t>(fl);
  }
  for (int k = 0; k < 8; ++k) w[k] = ((k & 1 ? hi[0] : lo[0]) * (k & 2 ? hi[1] : lo[1])) * (k & 4 ? hi[2] : lo[2]);
  if (lv.dense) {
    for (int k = 0; k < 8; ++k) {
      std::uint32_t i = (b[0] + (k & 1)) + (b[1] + (k >> 1 & 1)) * lv.res + (b[2] + (k >> 2 & 1)) * lv.res2;
      if (i >= lv.size) i %= lv.size;  // only the far corner of a point on the upper face
      idx[k] = lv.offset + i;
    }
  } else {
    const std::uint32_t hx[2] = {b[0] * HashGrid::kPrimes[0], (b[0] + 1) * HashGrid::kPrimes[0]};
    const std::uint32_t hy[2] = {b[1] * HashGrid::kPrimes[1], (b[1] + 1) * HashGrid::kPrimes[1]};
    const std::uint32_t hz[2] = {b[2] * HashGrid::kPrimes[2], (b[2] + 1) * HashGrid::kPrimes[2]};
    const std::uint32_t mask = lv.size - 1;
    for (int k = 0; k < 8; ++k) idx[k] = lv.offset + ((hx[k & 1] ^ hy[k >> 1 & 1] ^ hz[k >> 2 & 1]) & mask);
  }
}

// Level l's features of points [a, b) into `out` (F floats a point, contiguous).
template <int F>
void encode_level(const LevelView& lv, const float* params, const float* x, std::size_t a, std::size_t b, float* out) {
  std::uint32_t idx[8];
  float w[8];
  for (std::size_t i = a; i < b; ++i) {
    corners(lv, x + 3 * i, idx, w);
    float acc[F] = {};
    for (int k = 0; k < 8; ++k)  // in corner order: the eight reads overlap, the sums stay in registers
      for (int f = 0; f < F; ++f)
        acc[f] += w[k] * params[static_cast<std::size_t>(idx[k]) * F + static_cast<std::size_t>(f)];
    for (int f = 0; f < F; ++f) out[(i - a) * F + static_cast<std::size_t>(f)] = acc[f];
  }
}

// Scatter of level l's gradients (F floats a point, contiguous from d) for points [0, n), in order.
template <int F>
void backward_level(const LevelView& lv, const float* x, std::size_t n, const float* d, float* grad,
                    std::uint8_t* touched) {
  std::uint32_t idx[8];
  float w[8];
  for (std::size_t i = 0; i < n; ++i) {
    corners(lv, x + 3 * i, idx, w);
    float dl[F];
    for (int f = 0; f < F; ++f) dl[f] = d[i * F + static_cast<std::size_t>(f)];
    for (int k = 0; k < 8; ++k) {
      float* g = grad + static_cast<std::size_t>(idx[k]) * F;
      for (int f = 0; f < F; ++f) g[f] += w[k] * dl[f];
    }
    if (touched)
      for (int k = 0; k < 8; ++k) touched[idx[k]] = 1;
  }
}

template <class Fn>
void with_features(int F, const Fn& fn) {
  switch (F) {
    case 1:
      fn(std::integral_constant<int, 1>{});
      break;
    case 2:
      fn(std::integral_constant<int, 2>{});
      break;
    case 3:
      fn(std::integral_constant<int, 3>{});
      break;
    case 4:
      fn(std::integral_constant<int, 4>{});
      break;
    case 5:
      fn(std::integral_constant<int, 5>{});
      break;
    case 6:
      fn(std::integral_constant<int, 6>{});
      break;
    case 7:
      fn(std::integral_constant<int, 7>{});
      break;
    default:
      fn(std::integral_constant<int, 8>{});
      break;  // (the constructor allows 1..8)
  }
}
}  // namespace

// Both passes go level after level, so that one level's table (and its gradients) stays in cache
// over all points, with the points' features of a level kept together (level-major scratch,
// transposed to or from the row-major n × L·F matrices in one pass).
void HashGrid::encode(const float* x, std::size_t n, float* out, int threads) const {
  const int F = config_.features, L = config_.levels;
  const std::size_t stride = static_cast<std::size_t>(L * F), Fz = static_cast<std::size_t>(F);
  parallel_ranges(n, thread_count(threads, n), [&](std::size_t a, std::size_t b, int) {
    thread_local std::vector<float> level_major;
    level_major.resize((b - a) * stride);
    with_features(F, [&](auto Fc) {
      for (int l = 0; l < L; ++l)
        encode_level<decltype(Fc)::value>(LevelView(levels_[static_cast<std::size_t>(l)]), params_.data(), x, a, b,
                                          level_major.data() + static_cast<std::size_t>(l) * (b - a) * Fz);
    });
    for (std::size_t i = a; i < b; ++i)
      for (int l = 0; l < L; ++l)
        for (std::size_t f = 0; f < Fz; ++f)
          out[i * stride + static_cast<std::size_t>(l) * Fz + f] =
              level_major[(static_cast<std::size_t>(l) * (b - a) + (i - a)) * Fz + f];
  });
}

// Threads take whole levels (level l to thread l mod T): every entry gets its contributions in
// point order, whatever the thread count, and no thread needs a gradient buffer of its own.
void HashGrid::backward(const float* x, std::size_t n, const float* d_out, float* grad,
                        std::vector<std::uint8_t>* touched, int threads) const {
  const int F = config_.features, L = config_.levels;
  const std::size_t stride = static_cast<std::size_t>(L * F), Fz = static_cast<std::size_t>(F);
  if (touched) touched->resize(entries_, 0);
  const int parts = std::min(thread_count(threads, n), L);
  std::vector<float> level_major(n * stride);
  parallel_ranges(n, parts, [&](std::size_t a, std::size_t b, int) {
    for (std::size_t i = a; i < b; ++i)
      for (int l = 0; l < L; ++l)
        for (std::size_t f = 0; f < Fz; ++f)
          level_major[(static_cast<std::size_t>(l) * n + i) * Fz + f] =
              d_out[i * stride + static_cast<std::size_t>(l) * Fz + f];
  });
  parallel_ranges(static_cast<std::size_t>(parts), parts, [&](std::size_t, std::size_t, int part) {
    with_features(F, [&](auto Fc) {
      for (int l = part; l < L; l += parts)
        backward_level<decltype(Fc)::value>(LevelView(levels_[static_cast<std::size_t>(l)]), x, n,
                                            level_major.data() + static_cast<std::size_t>(l) * n * Fz, grad,
                                            touched ? touched->data() : nullptr);
    });
  });
}

}  // namespace sd
