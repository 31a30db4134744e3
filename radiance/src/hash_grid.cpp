#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/hash_grid.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>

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
  if (c.levels < 1 || c.levels > 32) throw InvalidInput("hash grid: levels must be in 1..32, not " + std::to_string(c.levels));
  if (c.features < 1 || c.features > 8) throw InvalidInput("hash grid: features must be in 1..8, not " + std::to_string(c.features));
  if (c.log2_table < 4 || c.log2_table > 24)
    throw InvalidInput("hash grid: log2 table size must be in 4..24, not " + std::to_string(c.log2_table));
  if (c.base_resolution < 1 || c.max_resolution < c.base_resolution)
    throw InvalidInput("hash grid: resolutions must satisfy 1 <= N_min <= N_max");
  const std::uint32_t T = 1u << c.log2_table;
  const double b = c.levels > 1 ? std::exp((std::log(double(c.max_resolution)) - std::log(double(c.base_resolution))) / (c.levels - 1)) : 1.0;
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
// Corner indices (absolute, into params) and trilinear weights of point x at level l.
struct Corners {
  std::uint32_t idx[8];
  float w[8];
};
inline void corners(const HashGrid& g, int l, const float* x, Corners& out) {
  const HashGrid::Level& lv = g.levels()[static_cast<std::size_t>(l)];
  float frac[3];
  std::uint32_t base[3];
  for (int a = 0; a < 3; ++a) {
    const float xa = std::clamp(x[a], 0.0f, 1.0f);
    const float pos = xa * static_cast<float>(lv.scale) + 0.5f;
    const float fl = std::floor(pos);
    frac[a] = pos - fl;
    base[a] = static_cast<std::uint32_t>(fl);
  }
  for (int k = 0; k < 8; ++k) {
    std::array<std::uint32_t, 3> c;
    float w = 1;
    for (int a = 0; a < 3; ++a) {
      const bool up = (k >> a) & 1;
      c[a] = base[a] + (up ? 1 : 0);
      w *= up ? frac[a] : 1 - frac[a];
    }
    out.idx[k] = static_cast<std::uint32_t>(lv.offset) + g.index(l, c);
    out.w[k] = w;
  }
}
}  // namespace

void HashGrid::encode(const float* x, std::size_t n, float* out, int threads) const {
  const int F = config_.features, L = config_.levels;
  const std::size_t stride = static_cast<std::size_t>(L * F);
  parallel_ranges(n, thread_count(threads, n), [&](std::size_t a, std::size_t b, int) {
    Corners cs;
    // Level after level, so that one level's table stays in cache over the whole range; the
    // corner sums in registers, so the eight table reads of a point overlap.
    for (int l = 0; l < L; ++l)
      for (std::size_t i = a; i < b; ++i) {
        corners(*this, l, x + 3 * i, cs);
        float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        for (int k = 0; k < 8; ++k) {
          const float* p = &params_[static_cast<std::size_t>(cs.idx[k]) * static_cast<std::size_t>(F)];
          for (int f = 0; f < F; ++f) acc[f] += cs.w[k] * p[f];
        }
        float* o = out + i * stride + static_cast<std::size_t>(l * F);
        for (int f = 0; f < F; ++f) o[f] = acc[f];
      }
  });
}

void HashGrid::backward(const float* x, std::size_t n, const float* d_out, float* grad, std::vector<std::uint8_t>* touched,
                        int threads) const {
  const int F = config_.features, L = config_.levels;
  const int parts = thread_count(threads, n);
  if (touched) touched->resize(entries_, 0);
  const std::size_t np = params_.size();
  // One gradient buffer per range beyond the first (which writes into grad directly), summed in order.
  std::vector<std::vector<float>> extra(static_cast<std::size_t>(parts > 1 ? parts - 1 : 0));
  std::vector<std::vector<std::uint8_t>> hit(static_cast<std::size_t>(parts > 1 ? parts - 1 : 0));
  parallel_ranges(n, parts, [&](std::size_t a, std::size_t b, int p) {
    float* gb = grad;
    if (p > 0) {
      extra[static_cast<std::size_t>(p - 1)].assign(np, 0.0f);
      gb = extra[static_cast<std::size_t>(p - 1)].data();
    }
    std::uint8_t* h = nullptr;
    if (touched) {
      if (p == 0) h = touched->data();
      else hit[static_cast<std::size_t>(p - 1)].assign(entries_, 0), h = hit[static_cast<std::size_t>(p - 1)].data();
    }
    Corners cs;
    // Level after level as encode (each entry still gets its contributions in sample order).
    for (int l = 0; l < L; ++l)
      for (std::size_t i = a; i < b; ++i) {
        const float* d = d_out + i * static_cast<std::size_t>(L * F) + static_cast<std::size_t>(l * F);
        float dl[8];
        for (int f = 0; f < F; ++f) dl[f] = d[f];
        corners(*this, l, x + 3 * i, cs);
        for (int k = 0; k < 8; ++k) {
          float* g = gb + static_cast<std::size_t>(cs.idx[k]) * static_cast<std::size_t>(F);
          for (int f = 0; f < F; ++f) g[f] += cs.w[k] * dl[f];
          if (h) h[cs.idx[k]] = 1;
        }
      }
  });
  for (const auto& e : extra)
    for (std::size_t j = 0; j < np; ++j) grad[j] += e[j];
  if (touched)
    for (const auto& h : hit)
      for (std::size_t j = 0; j < entries_; ++j) (*touched)[j] |= h[j];
}

}  // namespace sd
