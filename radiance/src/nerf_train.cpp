// Training a NerfModel on a dataset: the CPU recipe, its memory, the loop, box refinement.
#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/volume.h>
#include <sd/radiance/warp.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "ray_batch.h"

namespace sd {

namespace fs = std::filesystem;

TrainOptions cpu_train_options() {
  TrainOptions o;
  o.field.grid = {12, 2, 16, 16, 512};
  o.field.density_hidden = 64, o.field.colour_hidden = 64;
  o.steps = 4000, o.batch_rays = 2048, o.march_steps = 256, o.occupancy.resolution = 64;
  return o;
}

TrainingMemory training_memory(const TrainOptions& o, double image_pixels) {
  const RadianceField::Sizes sz = RadianceField::parameter_counts(o.field);
  const FieldConfig& c = o.field;
  TrainingMemory m;
  // Parameters, gradients and two Adam moments, in float; the grid's touched flags.
  m.model = 16.0 * double(sz.grid + sz.density + sz.colour) + double(sz.grid) / double(c.grid.features);
  m.model += 5.0 * std::pow(double(o.occupancy.resolution), 3.0);
  // A ray crosses the unit cube's diagonal in march_steps steps at most.
  const double per_ray = std::min<double>(o.max_samples_per_ray, o.march_steps);
  const double encoded = double(c.grid.levels) * c.grid.features;
  const double activations = encoded + c.density_hidden + c.geometry_features +
                             (c.geometry_features + RadianceField::kDirFeatures) +
                             double(c.colour_hidden) * c.colour_layers + 3;
  // Per sample: position, direction, t, dt, σ, rgb and their gradients; activations forward and back.
  m.batch = double(o.batch_rays) * per_ray * 4.0 * (16.0 + 2.0 * activations);
  m.images = image_pixels * 4.0 * 4.0;
  return m;
}

NerfModel train_nerf(const Dataset& data, const TrainOptions& o) {
  if (data.cameras.empty() || data.cameras.size() != data.images.size())
    throw InvalidInput("train: the dataset has no images");
  if (o.steps < 0 || o.batch_rays < 1) throw InvalidInput("train: steps must be ≥ 0 and batch rays ≥ 1");
  NerfModel m(o.field, o.occupancy, data.box_lo, data.box_hi, o.march_steps, o.seed,
              o.outer.value_or(data.bounds.wants_outer));
  RadianceField& f = m.field();
  AdamOptions ag;
  ag.lr = o.lr, ag.skip_zero_gradients = true;
  AdamOptions am = ag;
  am.skip_zero_gradients = false, am.l2 = o.l2;
  Adam grid_adam(f.grid().params().size(), ag), dens_adam(f.density_mlp().params().size(), am),
      col_adam(f.colour_mlp().params().size(), am);
  RadianceField::Gradients grads;
  grads.reset(f);
  grads.touched.clear();  // not tracked: the hash-grid Adam skips entries whose gradient is zero
  RadianceField::Batch batch;
  Rng rng(o.seed * 0x9E3779B97F4A7C15ull + 17);
  detail::RayBatch rays;
  std::vector<float> sigma, rgb, d_sigma, d_rgb, gt, bgs;
  const int cap = o.max_samples_per_ray;
  TrainOptions::Stats phases;
  using Clock = std::chrono::steady_clock;
  auto lap = [t = Clock::now()](double& into) mutable {
    const auto now = Clock::now();
    into += std::chrono::duration<double>(now - t).count();
    t = now;
  };
  double ignored = 0;
  for (int step = 0; step < o.steps; ++step) {
    lap(ignored);
    if (step >= o.occupancy_warmup && (step - o.occupancy_warmup) % o.occupancy_interval == 0)
      m.update_occupancy(step < 256 ? 1.0 : 0.5, rng.next(),
                         o.threads);  // all cells at first, then half (as Instant-NGP)
    lap(phases.occupancy);
    // A batch of random pixels from random images, each over a random background.
    rays.clear(), gt.clear(), bgs.clear();
    for (int r = 0; r < o.batch_rays; ++r) {
      const std::size_t img = static_cast<std::size_t>(rng.next() % data.images.size());
      const Camera& cam = data.cameras[img];
      const Image& im = data.images[img];
      const int px = static_cast<int>(rng.next() % static_cast<std::uint64_t>(cam.width)),
                py = static_cast<int>(rng.next() % static_cast<std::uint64_t>(cam.height));
      float bg[3];
      for (int k = 0; k < 3; ++k) {
        const float u = static_cast<float>(rng.uniform());  // drawn either way: same pixels for any background
        bg[k] = o.background ? (*o.background)[static_cast<std::size_t>(k)] : u;
      }
      const float a = im.channels == 4 ? im.at(px, py, 3) : 1.0f;
      for (int k = 0; k < 3; ++k) gt.push_back(im.at(px, py, k) * a + bg[k] * (1 - a)), bgs.push_back(bg[k]);
      float ro[3], rd[3];
      camera_ray(cam, px, py, ro, rd);
      rays.add(m, ro, rd, static_cast<float>(rng.uniform()), cap);
    }
    const std::size_t ns = rays.samples();
    sigma.resize(ns), rgb.resize(3 * ns), d_sigma.assign(ns, 0.0f), d_rgb.assign(3 * ns, 0.0f);
    phases.samples += ns;
    if (m.outer())
      for (std::size_t k = 0; k < ns; ++k) phases.samples_in_box += m.in_box(rays.x.data() + 3 * k);
    else
      phases.samples_in_box += ns;
    lap(phases.rays);
    if (ns) f.forward(rays.x.data(), rays.dirs.data(), ns, sigma.data(), rgb.data(), batch, o.threads);
    lap(phases.forward);
    double loss = 0;
    const float norm = 2.0f / (3.0f * static_cast<float>(o.batch_rays));
    for (int r = 0; r < o.batch_rays; ++r) {
      const int a = rays.start[static_cast<std::size_t>(r)], n = rays.start[static_cast<std::size_t>(r) + 1] - a;
      const std::array<float, 3> bg{bgs[3 * r], bgs[3 * r + 1], bgs[3 * r + 2]};
      const Composite c = composite(sigma.data() + a, rgb.data() + 3 * a, rays.t.data() + a, rays.dt.data() + a, n, bg);
      std::array<float, 3> g;
      for (int k = 0; k < 3; ++k) {
        const float e = c.rgb[static_cast<std::size_t>(k)] - gt[3 * static_cast<std::size_t>(r) + k];
        loss += double(e) * e;
        g[static_cast<std::size_t>(k)] = norm * e;
      }
      if (n)
        composite_backward(sigma.data() + a, rgb.data() + 3 * a, rays.dt.data() + a, n, bg, c, g, 0.0f,
                           d_sigma.data() + a, d_rgb.data() + 3 * a);
    }
    loss /= 3.0 * o.batch_rays;
    lap(phases.composite);
    if (ns) {
      std::fill(grads.grid.begin(), grads.grid.end(), 0.0f);
      std::fill(grads.density.begin(), grads.density.end(), 0.0f);
      std::fill(grads.colour.begin(), grads.colour.end(), 0.0f);
      f.backward(batch, d_sigma.data(), d_rgb.data(), grads, o.threads);
      lap(phases.backward);
      const double frac = o.steps > 1 ? static_cast<double>(step) / (o.steps - 1) : 0.0;
      const float lr = static_cast<float>(o.lr * std::pow(double(o.lr_final) / o.lr, frac));
      grid_adam.options().lr = dens_adam.options().lr = col_adam.options().lr = lr;
      grid_adam.step(f.grid().params().data(), grads.grid.data());
      dens_adam.step(f.density_mlp().params().data(), grads.density.data());
      col_adam.step(f.colour_mlp().params().data(), grads.colour.data());
      lap(phases.optimizer);
    }
    if (o.stats) *o.stats = phases;
    if (o.progress) o.progress(step + 1, loss, loss > 0 ? -10 * std::log10(loss) : 200.0, ns);
    if (o.inspect && o.inspect_interval > 0 && ((step + 1) % o.inspect_interval == 0 || step + 1 == o.steps))
      o.inspect(step + 1, m);
  }
  return m;
}

SceneBox refine_box_from_density(const Dataset& data, const TrainOptions& options, int steps,
                                 const std::function<void(int)>& progress) {
  TrainOptions w;
  w.field.grid = {8, 2, 14, 16, 128};
  w.field.density_hidden = 32, w.field.colour_hidden = 32;
  w.steps = steps, w.batch_rays = 1024, w.march_steps = 128, w.max_samples_per_ray = 256;
  w.occupancy = options.occupancy, w.occupancy_warmup = 0, w.occupancy_interval = 16;
  w.seed = options.seed, w.threads = options.threads, w.background = options.background;
  w.lr = options.lr, w.lr_final = options.lr;
  if (progress) w.progress = [&](int step, double, double, std::size_t) { progress(step); };
  NerfModel m = train_nerf(data, w);
  m.update_occupancy(1.0, options.seed + 1, options.threads);
  const OccupancyGrid& g = m.occupancy();
  const int r = g.resolution();
  std::vector<int> cells[3];
  for (int k = 0; k < r; ++k)
    for (int j = 0; j < r; ++j)
      for (int i = 0; i < r; ++i)
        if (g.occupied_cell(i, j, k)) cells[0].push_back(i), cells[1].push_back(j), cells[2].push_back(k);
  SceneBox b = data.bounds;
  if (cells[0].empty()) {
    b.reason += "; a warm-up found no density to refine it with";
    return b;
  }
  b.rule = "data";
  for (std::size_t a = 0; a < 3; ++a) {
    std::vector<int>& c = cells[a];
    std::sort(c.begin(), c.end());
    const double lo_cell = c[static_cast<std::size_t>(0.005 * static_cast<double>(c.size() - 1))];
    const double hi_cell = c[static_cast<std::size_t>(0.995 * static_cast<double>(c.size() - 1))] + 1.0;
    const double ext = data.box_hi[a] - data.box_lo[a], cell = ext / r;
    double lo = data.box_lo[a] + lo_cell * cell, hi = data.box_lo[a] + hi_cell * cell;
    const double grow = 2 * cell + 0.05 * (hi - lo);
    lo = std::max<double>(data.box_lo[a], lo - grow), hi = std::min<double>(data.box_hi[a], hi + grow);
    b.lo[a] = static_cast<float>(lo), b.hi[a] = static_cast<float>(hi);
  }
  b.cameras_inside = cameras_inside(data.cameras, b.lo, b.hi);
  char msg[200];
  std::snprintf(msg, sizeof msg, "%s, refined by a %d-step warm-up to where density accumulated (%.1f %% of its cells)",
                data.bounds.rule.c_str(), steps, 100 * g.occupied_fraction());
  b.reason = msg;
  return b;
}

}  // namespace sd
