#include <ceres/cubic_interpolation.h>
#include <sd/core/coords/binding.h>
#include <sd/core/error.h>
#include <sd/optim/boundary.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace sd {

namespace {
// The squared distance transform of a sampled function in one dimension (Felzenszwalb and
// Huttenlocher, "Distance transforms of sampled functions", 2012): d(p) = min_q (p − q)² + f(q),
// by the lower envelope of the parabolas rooted at each q. f, d: n values at stride `stride`.
void edt_1d(const double* f, double* d, int n, std::size_t stride, std::vector<int>& v, std::vector<double>& z) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  v.assign(static_cast<std::size_t>(n), 0);
  z.assign(static_cast<std::size_t>(n) + 1, 0);
  auto F = [&](int q) { return f[static_cast<std::size_t>(q) * stride]; };
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (F(q) == inf) continue;  // no parabola here
    double s = -inf;
    while (k >= 0) {
      const int r = v[static_cast<std::size_t>(k)];
      s = ((F(q) + double(q) * q) - (F(r) + double(r) * r)) / (2.0 * (q - r));
      if (s > z[static_cast<std::size_t>(k)]) break;
      --k;
    }
    ++k;
    v[static_cast<std::size_t>(k)] = q;
    z[static_cast<std::size_t>(k)] = k == 0 ? -inf : s;
    z[static_cast<std::size_t>(k) + 1] = inf;
  }
  if (k < 0) {  // no finite sample: everything stays infinite
    for (int p = 0; p < n; ++p) d[static_cast<std::size_t>(p) * stride] = inf;
    return;
  }
  int j = 0;
  for (int p = 0; p < n; ++p) {
    while (z[static_cast<std::size_t>(j) + 1] < p) ++j;
    const int r = v[static_cast<std::size_t>(j)];
    d[static_cast<std::size_t>(p) * stride] = double(p - r) * (p - r) + F(r);
  }
}

// Squared Euclidean distance of every cell of a w × h grid to the nearest cell where `feature`.
std::vector<double> squared_distance(const std::vector<char>& feature, int w, int h) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  std::vector<double> f(feature.size()), g(feature.size());
  for (std::size_t p = 0; p < feature.size(); ++p) f[p] = feature[p] ? 0.0 : inf;
  std::vector<int> v;
  std::vector<double> z;
  for (int y = 0; y < h; ++y)  // rows, then columns of the row result
    edt_1d(f.data() + static_cast<std::size_t>(y) * w, g.data() + static_cast<std::size_t>(y) * w, w, 1, v, z);
  for (int x = 0; x < w; ++x) edt_1d(g.data() + x, f.data() + x, h, static_cast<std::size_t>(w), v, z);
  return f;
}
}  // namespace

DistanceField signed_distance(const std::vector<float>& inside, int width, int height, int pad) {
  if (width < 1 || height < 1 || pad < 0 || inside.size() != static_cast<std::size_t>(width) * height)
    throw InvalidInput("signed distance: " + std::to_string(inside.size()) + " values for a " + std::to_string(width) +
                       "x" + std::to_string(height) + " image");
  DistanceField out;
  out.width = width, out.height = height, out.pad = pad;
  const int W = width + 2 * pad, H = height + 2 * pad;
  std::vector<char> in(static_cast<std::size_t>(W) * H, 0), out_mask(in.size(), 1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const bool b = inside[static_cast<std::size_t>(y) * width + x] >= 0.5f;
      const std::size_t q = static_cast<std::size_t>(y + pad) * W + static_cast<std::size_t>(x + pad);
      in[q] = b, out_mask[q] = !b;
    }
  const std::vector<double> to_in = squared_distance(in, W, H), to_out = squared_distance(out_mask, W, H);
  const double far = double(W) + H;  // stands in for "no such pixel anywhere"
  out.values.resize(in.size());
  for (std::size_t q = 0; q < in.size(); ++q)
    out.values[q] = in[q] ? -(std::min(far, std::sqrt(to_out[q])) - 0.5) : std::min(far, std::sqrt(to_in[q])) - 0.5;
  return out;
}

std::vector<RimPoint> rim_points(const Gaussians& g, const CageBinding& binding, const Camera& cam,
                                 const DistanceField& field, double reach) {
  if (binding.points() != g.size())
    throw InvalidInput("rim points: a binding of " + std::to_string(binding.points()) + " points for " +
                       std::to_string(g.size()) + " Gaussians");
  if (field.width != cam.width || field.height != cam.height)
    throw InvalidInput("rim points: a distance field of " + std::to_string(field.width) + "x" +
                       std::to_string(field.height) + " for camera '" + cam.name + "'");
  const ceres::Grid2D<double, 1> grid(field.values.data(), -field.pad, field.height + field.pad, -field.pad,
                                      field.width + field.pad);
  const ceres::BiCubicInterpolator<ceres::Grid2D<double, 1>> interp(grid);
  const int W = cam.width, H = cam.height;
  // Candidates: centres within `reach` of the outline, listed per pixel (CSR).
  struct Candidate {
    std::uint32_t i;
    double x, y;
  };
  std::vector<std::pair<std::uint32_t, Candidate>> found;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    if (binding.inside(i) < 0.5f) continue;  // kept where it is: the cage cannot move it
    const float opacity = 1.0f / (1.0f + std::exp(-g.opacity_logits(i)));
    if (!(opacity >= 0.2f)) continue;
    double depth = 0;
    const Eigen::Vector2d p = cam.project(g.means.row(i).transpose().cast<double>(), &depth);
    if (!(depth > 0.2) || !(p.x() >= -0.5 && p.y() >= -0.5 && p.x() < W - 0.5 && p.y() < H - 0.5)) continue;
    const int px = static_cast<int>(std::lround(p.x())), py = static_cast<int>(std::lround(p.y()));
    if (std::abs(field.at(px, py)) > reach + 1) continue;
    found.push_back({static_cast<std::uint32_t>(py * W + px), Candidate{static_cast<std::uint32_t>(i), p.x(), p.y()}});
  }
  std::stable_sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::size_t> start(static_cast<std::size_t>(W) * H + 1, 0);
  for (const auto& f : found) ++start[f.first + 1];
  for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
  // For each pixel just inside the outline, the nearest candidate centre within `reach`.
  const int R = static_cast<int>(std::ceil(reach));
  std::vector<std::uint32_t> chosen;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (field.at(x, y) >= 0) continue;
      bool rim = false;
      for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) rim = rim || field.at(x + dx, y + dy) > 0;
      if (!rim) continue;
      double best = reach * reach;
      std::int64_t pick = -1;
      for (int qy = std::max(0, y - R); qy <= std::min(H - 1, y + R); ++qy)
        for (int qx = std::max(0, x - R); qx <= std::min(W - 1, x + R); ++qx) {
          const std::size_t q = static_cast<std::size_t>(qy) * W + qx;
          for (std::size_t k = start[q]; k < start[q + 1]; ++k) {
            const Candidate& c = found[k].second;
            const double d2 = (c.x - x) * (c.x - x) + (c.y - y) * (c.y - y);
            if (d2 < best) best = d2, pick = c.i;
          }
        }
      if (pick >= 0) chosen.push_back(static_cast<std::uint32_t>(pick));
    }
  std::sort(chosen.begin(), chosen.end());
  chosen.erase(std::unique(chosen.begin(), chosen.end()), chosen.end());
  std::vector<RimPoint> out;
  out.reserve(chosen.size());
  for (std::uint32_t i : chosen) {
    const Eigen::Vector2d p = cam.project(g.means.row(i).transpose().cast<double>());
    double f = 0;
    interp.Evaluate(p.y(), p.x(), &f, nullptr, nullptr);
    out.push_back({i, f});
  }
  return out;
}

}  // namespace sd
