#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/field.h>
#include <sd/radiance/occupancy.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace sd {

OccupancyGrid::OccupancyGrid(const OccupancyOptions& o) : o_(o) {
  if (o.resolution < 1 || o.resolution > 512)
    throw InvalidInput("occupancy grid: resolution must be in 1..512, not " + std::to_string(o.resolution));
  const std::size_t n = static_cast<std::size_t>(o.resolution) * o.resolution * o.resolution;
  values_.assign(n, 0.0f);
  bits_.assign(n, 1);
}

void OccupancyGrid::fill() { std::fill(bits_.begin(), bits_.end(), 1); }

void OccupancyGrid::update(const RadianceField& field, float step, double fraction, std::uint64_t seed, int threads,
                           const float* cell_step_scale) {
  const int r = o_.resolution;
  const std::size_t n = values_.size();
  Rng rng(seed);
  std::vector<std::uint32_t> cells;
  std::vector<float> pts;
  for (std::size_t c = 0; c < n; ++c) {
    if (fraction < 1 && rng.uniform() >= fraction) continue;
    const int i = static_cast<int>(c % r), j = static_cast<int>((c / r) % r),
              k = static_cast<int>(c / (static_cast<std::size_t>(r) * r));
    cells.push_back(static_cast<std::uint32_t>(c));
    pts.push_back(static_cast<float>((i + rng.uniform()) / r));
    pts.push_back(static_cast<float>((j + rng.uniform()) / r));
    pts.push_back(static_cast<float>((k + rng.uniform()) / r));
  }
  std::vector<float> sigma(cells.size());
  // In batches, so memory stays small for large grids.
  constexpr std::size_t kBatch = 1 << 16;
  for (std::size_t a = 0; a < cells.size(); a += kBatch) {
    const std::size_t m = std::min(kBatch, cells.size() - a);
    field.density(pts.data() + 3 * a, m, sigma.data() + a, threads);
  }
  for (std::size_t t = 0; t < cells.size(); ++t) {
    float& v = values_[cells[t]];
    v = std::max(v * o_.decay, sigma[t]);
  }
  step_ = step;
  // A cell is occupied when its optical thickness per step reaches the threshold, or the mean
  // over the grid when that is lower (Instant-NGP's min(threshold, mean density)): an untrained
  // field is thin everywhere, and skipping starts from the first updates without emptying it.
  auto thickness = [&](std::size_t c) {
    return double(values_[c]) * step * (cell_step_scale ? cell_step_scale[c] : 1.0f);
  };
  double mean = 0;
  for (std::size_t c = 0; c < n; ++c) mean += thickness(c);
  mean /= static_cast<double>(n);
  const double threshold = std::min<double>(o_.threshold, mean);
  for (std::size_t c = 0; c < n; ++c) bits_[c] = thickness(c) >= threshold ? 1 : 0;
}

bool OccupancyGrid::occupied(const float x[3]) const {
  const int r = o_.resolution;
  int c[3];
  for (int a = 0; a < 3; ++a) c[a] = std::clamp(static_cast<int>(x[a] * r), 0, r - 1);
  return bits_[index(c[0], c[1], c[2])] != 0;
}

double OccupancyGrid::occupied_fraction() const {
  std::size_t k = 0;
  for (auto b : bits_) k += b;
  return static_cast<double>(k) / static_cast<double>(bits_.size());
}

void OccupancyGrid::set_state(std::vector<float> values, std::vector<std::uint8_t> bits) {
  if (values.size() != values_.size() || bits.size() != bits_.size())
    throw InvalidInput("occupancy grid: state of the wrong size");
  values_ = std::move(values), bits_ = std::move(bits);
}

}  // namespace sd
