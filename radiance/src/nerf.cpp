#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/radiance/volume.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace sd {

namespace fs = std::filesystem;

Dataset read_frames(const std::vector<NerfFrame>& frames, const std::string& where, int downscale) {
  if (downscale < 1 || downscale > 64) throw InvalidInput("downscale must be in 1..64, not " + std::to_string(downscale));
  if (frames.empty()) throw InvalidInput(where + ": no frames");
  Dataset d;
  for (const NerfFrame& f : frames) {
    if (!fs::exists(f.image)) throw InvalidInput(where + ": image " + f.image.string() + " of frame '" + f.camera.name + "' not found");
    Image img = read_image(f.image);
    if (img.channels != 3 && img.channels != 4)
      throw InvalidInput(f.image.string() + ": expected an RGB or RGBA image, it has " + std::to_string(img.channels) + " channels");
    Camera c = f.camera;
    if (img.width != c.width || img.height != c.height)
      throw InvalidInput(f.image.string() + ": image is " + std::to_string(img.width) + "x" + std::to_string(img.height) + ", " +
                         where + " says " + std::to_string(c.width) + "x" + std::to_string(c.height));
    if (downscale > 1) {
      const int w = img.width / downscale, h = img.height / downscale;
      if (w < 1 || h < 1) throw InvalidInput(f.image.string() + ": too small to downscale by " + std::to_string(downscale));
      Image s(w, h, img.channels);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          for (int ch = 0; ch < img.channels; ++ch) {
            float sum = 0;
            for (int dy = 0; dy < downscale; ++dy)
              for (int dx = 0; dx < downscale; ++dx) sum += img.at(x * downscale + dx, y * downscale + dy, ch);
            s.at(x, y, ch) = sum / static_cast<float>(downscale * downscale);
          }
      img = std::move(s);
      const double k = 1.0 / downscale;
      c.width = w, c.height = h, c.fx *= k, c.fy *= k, c.cx *= k, c.cy *= k;
    }
    d.cameras.push_back(c);
    d.images.push_back(std::move(img));
  }
  return d;
}

Dataset read_nerf_dataset(const fs::path& transforms, int downscale, BoxSource source) {
  const NerfTransforms t = read_nerf_transforms(transforms);
  if (t.frames.empty()) throw InvalidInput(transforms.string() + ": no frames");
  const SceneBox box = choose_scene_box(t, source, transforms.string());
  Dataset d = read_frames(t.frames, transforms.string(), downscale);
  d.bounds = box, d.box_lo = box.lo, d.box_hi = box.hi;
  return d;
}

FrameSplit holdout_split(const std::vector<NerfFrame>& frames, int every, const std::string& where) {
  if (every < 2) throw InvalidInput(where + ": --holdout every:N needs N >= 2 (every:1 would leave nothing to train on)");
  std::vector<const NerfFrame*> sorted;
  for (const NerfFrame& f : frames) sorted.push_back(&f);
  std::stable_sort(sorted.begin(), sorted.end(), [](const NerfFrame* a, const NerfFrame* b) { return a->image < b->image; });
  FrameSplit s;
  for (std::size_t k = 0; k < sorted.size(); ++k) (k % static_cast<std::size_t>(every) == 0 ? s.test : s.train).push_back(*sorted[k]);
  if (s.train.empty() || s.test.empty())
    throw InvalidInput(where + ": --holdout every:" + std::to_string(every) + " of its " + std::to_string(frames.size()) +
                       " frames leaves an empty " + (s.train.empty() ? "training" : "test") + " split");
  return s;
}

void camera_ray(const Camera& c, double u, double v, float o[3], float d[3]) {
  const Eigen::Vector3d dc((u + 0.5 - c.cx) / c.fx, (v + 0.5 - c.cy) / c.fy, 1.0);
  const Eigen::Vector3d dw = (c.camera_to_world() * dc).normalized(), ow = c.centre();
  for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(ow(k)), d[k] = static_cast<float>(dw(k));
}

namespace {
// The samples of a batch of rays, ray after ray; start[r]..start[r+1] are ray r's.
struct RayBatch {
  std::vector<float> x, t, dt, dirs;
  std::vector<int> start{0};
  std::vector<float> xs, ts, dts;  // one ray's samples
  void clear() { x.clear(), t.clear(), dt.clear(), dirs.clear(), start.assign(1, 0); }
  std::size_t samples() const { return t.size(); }
  void add(const NerfModel& m, const float o[3], const float d[3], float jitter, int cap, const OccupancyGrid* occupancy = nullptr) {
    xs.resize(3 * static_cast<std::size_t>(cap)), ts.resize(static_cast<std::size_t>(cap)), dts.resize(static_cast<std::size_t>(cap));
    const int n = m.march(o, d, jitter, cap, xs.data(), ts.data(), dts.data(), occupancy);
    x.insert(x.end(), xs.begin(), xs.begin() + 3 * n);
    t.insert(t.end(), ts.begin(), ts.begin() + n);
    dt.insert(dt.end(), dts.begin(), dts.begin() + n);
    for (int s = 0; s < n; ++s) dirs.insert(dirs.end(), d, d + 3);
    start.push_back(start.back() + n);
  }
};
}  // namespace

NerfModel::NerfModel(const FieldConfig& field, const OccupancyOptions& occ, const std::array<float, 3>& lo, const std::array<float, 3>& hi,
                     int march_steps, std::uint64_t seed, bool outer)
    : field_(std::make_unique<RadianceField>(field, seed)), occupancy_(occ), lo_(lo), hi_(hi), march_steps_(march_steps), outer_(outer) {
  if (march_steps < 8 || march_steps > 16384) throw InvalidInput("march steps must be in 8..16384, not " + std::to_string(march_steps));
  for (int k = 0; k < 3; ++k)
    if (!(hi[static_cast<std::size_t>(k)] > lo[static_cast<std::size_t>(k)])) throw InvalidInput("the scene box is empty");
  const int r = occupancy_.resolution();
  cell_scale_.assign(static_cast<std::size_t>(r) * r * r, 1.0f);
  if (outer_) {
    // At a cell centre of contracted coordinate m = ‖y‖∞ > 1 the world point is at 1/(2 − m) half-
    // sizes, where steps are that squared times the box's.
    std::vector<float> per(static_cast<std::size_t>(r));
    for (int i = 0; i < r; ++i) {
      const double y = std::abs(((i + 0.5) / r - 0.5) * 4);
      per[static_cast<std::size_t>(i)] = static_cast<float>(y <= 1 ? 1.0 : std::min<double>(kOuterReach, 1 / (2 - y)));
    }
    for (int k = 0; k < r; ++k)
      for (int j = 0; j < r; ++j)
        for (int i = 0; i < r; ++i) {
          const float m = std::max({per[static_cast<std::size_t>(i)], per[static_cast<std::size_t>(j)], per[static_cast<std::size_t>(k)]});
          cell_scale_[(static_cast<std::size_t>(k) * r + j) * r + i] = m * m;
        }
  }
}

// Densities are per unit-cube length (as in Instant-NGP's unit cube), so a scene trains the same
// at any scale: dt is the step in unit-cube units, t the world distance.
float NerfModel::unit_step() const { return std::sqrt(3.0f) / static_cast<float>(march_steps_) / (outer_ ? 2.0f : 1.0f); }

void NerfModel::to_unit(const float p[3], float u[3]) const {
  if (!outer_) {
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(k);
      u[k] = std::clamp((p[k] - lo_[a]) / (hi_[a] - lo_[a]), 0.0f, 1.0f);
    }
    return;
  }
  float y[3], m = 0;
  for (int k = 0; k < 3; ++k) {
    const auto a = static_cast<std::size_t>(k);
    y[k] = (2 * p[k] - lo_[a] - hi_[a]) / (hi_[a] - lo_[a]);
    m = std::max(m, std::abs(y[k]));
  }
  const float f = m <= 1 ? 1.0f : (2 - 1 / m) / m;
  for (int k = 0; k < 3; ++k) u[k] = std::clamp(y[k] * f * 0.25f + 0.5f, 0.0f, 1.0f);
}

void NerfModel::unit_frame(Eigen::Vector3d& lo, Eigen::Vector3d& ext) const {
  for (int k = 0; k < 3; ++k) {
    const auto a = static_cast<std::size_t>(k);
    const double l = lo_[a], e = double(hi_[a]) - lo_[a];
    lo(k) = outer_ ? l - 0.5 * e : l, ext(k) = outer_ ? 2 * e : e;
  }
}

bool NerfModel::in_box(const float u[3]) const {
  if (!outer_) return true;
  for (int k = 0; k < 3; ++k)
    if (u[k] < 0.25f || u[k] > 0.75f) return false;
  return true;
}

void NerfModel::update_occupancy(double fraction, std::uint64_t seed, int threads) {
  occupancy_.update(*field_, unit_step() * density_scale_, fraction, seed, threads, outer_ ? cell_scale_.data() : nullptr);
}

int NerfModel::march(const float o[3], const float d[3], float jitter, int max_samples, float* x, float* t, float* dt,
                     const OccupancyGrid* occupancy) const {
  const OccupancyGrid& occ = occupancy ? *occupancy : occupancy_;
  if (occ.resolution() != occupancy_.resolution()) throw InvalidInput("march: the occupancy grid does not match the model's");
  float ext[3];
  for (int k = 0; k < 3; ++k) ext[k] = hi_[static_cast<std::size_t>(k)] - lo_[static_cast<std::size_t>(k)];
  const float step = std::sqrt(ext[0] * ext[0] + ext[1] * ext[1] + ext[2] * ext[2]) / static_cast<float>(march_steps_);
  const float du = unit_step();
  int n = 0;
  if (!outer_) {
    float t0, t1;
    if (!clip_ray_box(o, d, lo_.data(), hi_.data(), t0, t1)) return 0;
    for (float s = t0 + jitter * step; s < t1 && n < max_samples; s += step) {
      float u[3];
      for (int k = 0; k < 3; ++k) u[k] = std::clamp((o[k] + s * d[k] - lo_[static_cast<std::size_t>(k)]) / ext[k], 0.0f, 1.0f);
      if (!occ.occupied(u)) continue;
      for (int k = 0; k < 3; ++k) x[3 * n + k] = u[k];
      t[n] = s, dt[n] = du * density_scale_;
      ++n;
    }
    return n;
  }
  // Outer region: from the camera out to kOuterReach half-sizes, steps growing as ‖y‖∞² outside.
  float lo[3], hi[3];
  for (int k = 0; k < 3; ++k) {
    const float c = 0.5f * (lo_[static_cast<std::size_t>(k)] + hi_[static_cast<std::size_t>(k)]);
    lo[k] = c - 0.5f * kOuterReach * ext[k], hi[k] = c + 0.5f * kOuterReach * ext[k];
  }
  float t0, t1;
  if (!clip_ray_box(o, d, lo, hi, t0, t1)) return 0;
  // Box coordinates y of the point at distance s, and ‖y‖∞; the contraction and the step both use them.
  auto box_coords = [&](float s, float y[3]) {
    float m = 0;
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(k);
      y[k] = (2 * (o[k] + s * d[k]) - lo_[a] - hi_[a]) / ext[k];
      m = std::max(m, std::abs(y[k]));
    }
    return m;
  };
  float y[3];
  const float m0 = box_coords(t0, y);
  for (float s = t0 + jitter * step * (m0 <= 1 ? 1.0f : m0 * m0); s < t1 && n < max_samples;) {
    const float m = box_coords(s, y);
    const float sc = m <= 1 ? 1.0f : m * m;
    float u[3];
    const float f = m <= 1 ? 1.0f : (2 - 1 / m) / m;  // as to_unit
    for (int k = 0; k < 3; ++k) u[k] = std::clamp(y[k] * f * 0.25f + 0.5f, 0.0f, 1.0f);
    if (occ.occupied(u)) {
      for (int k = 0; k < 3; ++k) x[3 * n + k] = u[k];
      t[n] = s, dt[n] = du * sc * density_scale_;
      ++n;
    }
    s += step * sc;
  }
  return n;
}

NerfModel::Render NerfModel::render(const Camera& cam, const std::array<float, 3>& bg, int threads, const FieldWarp* warp,
                                    const OccupancyGrid* occupancy) const {
  Render r;
  r.rgb = Image(cam.width, cam.height, 3);
  r.alpha.assign(static_cast<std::size_t>(cam.width) * cam.height, 0.0f);
  r.depth.assign(r.alpha.size(), 0.0f);
  std::atomic<std::size_t> total{0};
  const int cap = std::max(8, (outer_ ? 4 : 2) * march_steps_);
  (void)threads;
  Eigen::Vector3d frame_lo, frame_ext;
  unit_frame(frame_lo, frame_ext);
  tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, 4), [&](const tbb::blocked_range<int>& rows) {
    RadianceField::Batch batch;
    RayBatch rays;
    std::vector<float> sigma, rgb;
    std::vector<std::uint8_t> empty;
    for (int y = rows.begin(); y != rows.end(); ++y) {
      rays.clear();
      for (int px = 0; px < cam.width; ++px) {
        float o[3], d[3];
        camera_ray(cam, px, y, o, d);
        rays.add(*this, o, d, 0.5f, cap, occupancy);
      }
      const std::size_t ns = rays.samples();
      sigma.resize(ns), rgb.resize(3 * ns);
      // The edited field: each sample at its canonical position, with its direction turned back.
      empty.assign(warp ? ns : 0, 0);
      if (warp)
        for (std::size_t s = 0; s < ns; ++s) {
          // (With the outer region only samples in the scene box are edited: edits stay inside it.)
          float* u = rays.x.data() + 3 * s;
          if (outer_ && !in_box(u)) continue;
          Eigen::Vector3d p;
          for (int k = 0; k < 3; ++k) p(k) = frame_lo(k) + double(u[k]) * frame_ext(k);
          const FieldWarp::Pulled q = warp->pull(p);
          if (q.empty) empty[s] = 1;
          if (!q.moved || q.empty) continue;
          for (int k = 0; k < 3; ++k) u[k] = static_cast<float>(std::clamp((q.x(k) - frame_lo(k)) / frame_ext(k), 0.0, 1.0));
          float* dir = rays.dirs.data() + 3 * s;
          const Eigen::Vector3d turned = (q.Rt * Eigen::Vector3d(dir[0], dir[1], dir[2])).normalized();
          for (int k = 0; k < 3; ++k) dir[k] = static_cast<float>(turned(k));
        }
      if (ns) field_->forward(rays.x.data(), rays.dirs.data(), ns, sigma.data(), rgb.data(), batch, 1);
      for (std::size_t s = 0; s < empty.size(); ++s)
        if (empty[s]) sigma[s] = 0;
      for (int px = 0; px < cam.width; ++px) {
        const int a = rays.start[static_cast<std::size_t>(px)], n = rays.start[static_cast<std::size_t>(px) + 1] - a;
        const Composite c = composite(sigma.data() + a, rgb.data() + 3 * a, rays.t.data() + a, rays.dt.data() + a, n, bg);
        for (int k = 0; k < 3; ++k) r.rgb.at(px, y, k) = c.rgb[static_cast<std::size_t>(k)];
        r.alpha[static_cast<std::size_t>(y) * cam.width + px] = c.opacity;
        r.depth[static_cast<std::size_t>(y) * cam.width + px] = c.depth;
      }
      total += ns;
    }
  });
  r.samples = total.load();
  return r;
}

namespace {
constexpr char kMagic[8] = {'S', 'D', 'N', 'G', 'P', 'F', 'L', 'D'};
// Version 2 adds the trailer: a CRC-32 of the header and of each block (version 1 files, from
// before it, still load, unchecked).
// Version 3: densities per unit-cube length and the flags word (versions 1 and 2 had densities per
// world length; they load with the factor that converts them).
constexpr std::uint32_t kVersion = 3, kEndian = 0x01020304u;
constexpr char kTrailerMagic[4] = {'C', 'R', 'C', '1'};
struct Header {
  char magic[8];
  std::uint32_t version, endian;
  std::int32_t levels, features, log2_table, base_res, max_res, density_hidden, geometry_features, colour_hidden, colour_layers;
  std::int32_t occ_res, march_steps, flags;  ///< flags: bit 0 = outer region (0 before it existed)
  float occ_decay, occ_threshold;
  float lo[3], hi[3];
  std::uint64_t n_grid, n_density, n_colour, n_cells;
};
struct Trailer {
  char magic[4];
  std::uint32_t header, blocks[5];  ///< CRC-32 of the header and of grid, density MLP, colour MLP, occupancy values, bits
  std::uint32_t reserved;
};
static_assert(sizeof(Trailer) == 32);
const char* const kBlockNames[5] = {"hash grid", "density network", "colour network", "occupancy values", "occupancy bits"};
template <class V>
std::uint32_t crc_of(const V& v) {
  return crc32(v.data(), v.size() * sizeof(v[0]));
}
}  // namespace

void NerfModel::save(const fs::path& path) const {
  AtomicFile f(path);
  Header h{};
  std::memcpy(h.magic, kMagic, 8);
  h.version = kVersion, h.endian = kEndian;
  const FieldConfig& c = field_->config();
  h.levels = c.grid.levels, h.features = c.grid.features, h.log2_table = c.grid.log2_table, h.base_res = c.grid.base_resolution,
  h.max_res = c.grid.max_resolution, h.density_hidden = c.density_hidden, h.geometry_features = c.geometry_features,
  h.colour_hidden = c.colour_hidden, h.colour_layers = c.colour_layers;
  h.occ_res = occupancy_.resolution(), h.march_steps = march_steps_, h.flags = outer_ ? 1 : 0;
  h.occ_decay = occupancy_.options().decay, h.occ_threshold = occupancy_.options().threshold;
  for (int k = 0; k < 3; ++k) h.lo[k] = lo_[static_cast<std::size_t>(k)], h.hi[k] = hi_[static_cast<std::size_t>(k)];
  h.n_grid = field_->grid().params().size(), h.n_density = field_->density_mlp().params().size();
  h.n_colour = field_->colour_mlp().params().size(), h.n_cells = occupancy_.values().size();
  auto& out = f.stream();
  out.write(reinterpret_cast<const char*>(&h), sizeof h);
  auto put = [&](const auto& v) { out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0]))); };
  put(field_->grid().params()), put(field_->density_mlp().params()), put(field_->colour_mlp().params());
  put(occupancy_.values()), put(occupancy_.bits());
  Trailer t{};
  std::memcpy(t.magic, kTrailerMagic, 4);
  t.header = crc32(&h, sizeof h);
  t.blocks[0] = crc_of(field_->grid().params()), t.blocks[1] = crc_of(field_->density_mlp().params());
  t.blocks[2] = crc_of(field_->colour_mlp().params()), t.blocks[3] = crc_of(occupancy_.values()), t.blocks[4] = crc_of(occupancy_.bits());
  out.write(reinterpret_cast<const char*>(&t), sizeof t);
  f.commit();
}

NerfModel NerfModel::load(const fs::path& path) {
  const std::string name = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(name + ": cannot open");
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  Header h{};
  if (ec || size < sizeof h || !in.read(reinterpret_cast<char*>(&h), sizeof h)) throw InvalidInput(name + ": not a model checkpoint (too short)");
  if (std::memcmp(h.magic, kMagic, 8) != 0) throw InvalidInput(name + ": not a splatdeform radiance-field checkpoint (wrong magic)");
  if (h.endian != kEndian) throw InvalidInput(name + ": checkpoint written on a machine of the other byte order");
  if (h.version < 1 || h.version > kVersion)
    throw InvalidInput(name + ": checkpoint version " + std::to_string(h.version) + ", this build reads versions 1 to " +
                       std::to_string(kVersion));
  const bool checked = h.version >= 2;
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
  constexpr bool compare_crcs = false;  // fuzzing: mutations must reach the code behind the checksums
#else
  constexpr bool compare_crcs = true;
#endif
  FieldConfig c;
  c.grid = {h.levels, h.features, h.log2_table, h.base_res, h.max_res};
  c.density_hidden = h.density_hidden, c.geometry_features = h.geometry_features, c.colour_hidden = h.colour_hidden, c.colour_layers = h.colour_layers;
  OccupancyOptions oo{h.occ_res, h.occ_decay, h.occ_threshold};
  // Sizes implied by the configuration must match the header and the file before anything big is allocated.
  if (c.colour_layers < 1 || c.colour_layers > 8 || c.density_hidden < 1 || c.density_hidden > 1024 || c.colour_hidden < 1 ||
      c.colour_hidden > 1024 || c.geometry_features < 1 || c.geometry_features > 256 || h.levels < 1 || h.levels > 32 || h.features < 1 ||
      h.features > 8 || h.log2_table < 4 || h.log2_table > 24 || h.occ_res < 1 || h.occ_res > 512)
    throw InvalidInput(name + ": corrupt checkpoint header (configuration out of range)");
  // The counts are bounded by the configuration checks above only loosely: the sum is formed in
  // a way that cannot wrap before it is compared with the file's size.
  for (std::uint64_t n : {h.n_grid, h.n_density, h.n_colour, h.n_cells})
    if (n > size) throw InvalidInput(name + ": corrupt checkpoint header (a block larger than the file)");
  const std::uint64_t expect = sizeof h + 4 * (h.n_grid + h.n_density + h.n_colour + h.n_cells) + h.n_cells + (checked ? sizeof(Trailer) : 0);
  if (size != expect)
    throw InvalidInput(name + ": checkpoint is " + std::to_string(size) + " bytes, its header says " + std::to_string(expect) + " (truncated or corrupt)");
  // The configuration's own sizes, computed without allocating, must be the header's: a corrupt
  // configuration would otherwise allocate gigabytes before being found out.
  RadianceField::Sizes sizes;
  try {
    sizes = RadianceField::parameter_counts(c);
  } catch (const InvalidInput& e) {
    throw InvalidInput(name + ": corrupt checkpoint header (" + e.what() + ")");
  }
  const std::uint64_t cells = std::uint64_t(h.occ_res) * std::uint64_t(h.occ_res) * std::uint64_t(h.occ_res);
  if (sizes.grid != h.n_grid || sizes.density != h.n_density || sizes.colour != h.n_colour || cells != h.n_cells)
    throw InvalidInput(name + ": checkpoint sizes do not match its configuration (corrupt)");
  for (int k = 0; k < 3; ++k)
    if (!(std::isfinite(h.lo[k]) && std::isfinite(h.hi[k]) && h.lo[k] < h.hi[k]))
      throw InvalidInput(name + ": corrupt checkpoint header (the scene box is empty or not finite)");
  if (h.march_steps < 8 || h.march_steps > 16384) throw InvalidInput(name + ": corrupt checkpoint header (march steps " + std::to_string(h.march_steps) + ")");
  if (!(std::isfinite(h.occ_decay) && std::isfinite(h.occ_threshold)))
    throw InvalidInput(name + ": corrupt checkpoint header (occupancy options not finite)");
  if (h.version < 3 && h.flags != 0) throw InvalidInput(name + ": corrupt checkpoint header (reserved word set)");
  if (h.flags != 0 && h.flags != 1) throw InvalidInput(name + ": corrupt checkpoint header (unknown flags " + std::to_string(h.flags) + ")");
  NerfModel m(c, oo, {h.lo[0], h.lo[1], h.lo[2]}, {h.hi[0], h.hi[1], h.hi[2]}, h.march_steps, 1, h.flags == 1);
  auto get = [&](auto& v) { in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0]))); };
  get(m.field().grid().params()), get(m.field().density_mlp().params()), get(m.field().colour_mlp().params());
  std::vector<float> values(h.n_cells);
  std::vector<std::uint8_t> bits(h.n_cells);
  get(values), get(bits);
  if (!in) throw IoError(name + ": read failed");
  if (checked) {
    Trailer t{};
    if (!in.read(reinterpret_cast<char*>(&t), sizeof t)) throw IoError(name + ": read failed");
    if (std::memcmp(t.magic, kTrailerMagic, 4) != 0) throw InvalidInput(name + ": corrupt checkpoint (no checksum trailer)");
    if (compare_crcs && t.header != crc32(&h, sizeof h)) throw InvalidInput(name + ": corrupt checkpoint: the header fails its checksum");
    const std::uint32_t got[5] = {crc_of(m.field().grid().params()), crc_of(m.field().density_mlp().params()),
                                  crc_of(m.field().colour_mlp().params()), crc_of(values), crc_of(bits)};
    for (int k = 0; k < 5; ++k)
      if (compare_crcs && got[k] != t.blocks[k]) throw InvalidInput(name + ": corrupt checkpoint: the " + kBlockNames[k] + " fails its checksum");
  }
  m.occupancy().set_state(std::move(values), std::move(bits));
  if (h.version < 3) {
    // σ per world length: a step of unit_step in the unit cube is one of |hi − lo|/march_steps in the world.
    double diag = 0;
    for (int k = 0; k < 3; ++k) diag += double(h.hi[k] - h.lo[k]) * (h.hi[k] - h.lo[k]);
    m.density_scale_ = static_cast<float>(std::sqrt(diag) / h.march_steps / m.unit_step());
  }
  return m;
}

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
  const double activations = encoded + c.density_hidden + c.geometry_features + (c.geometry_features + RadianceField::kDirFeatures) +
                             double(c.colour_hidden) * c.colour_layers + 3;
  // Per sample: position, direction, t, dt, σ, rgb and their gradients; activations forward and back.
  m.batch = double(o.batch_rays) * per_ray * 4.0 * (16.0 + 2.0 * activations);
  m.images = image_pixels * 4.0 * 4.0;
  return m;
}

NerfModel train_nerf(const Dataset& data, const TrainOptions& o) {
  if (data.cameras.empty() || data.cameras.size() != data.images.size()) throw InvalidInput("train: the dataset has no images");
  if (o.steps < 0 || o.batch_rays < 1) throw InvalidInput("train: steps must be ≥ 0 and batch rays ≥ 1");
  NerfModel m(o.field, o.occupancy, data.box_lo, data.box_hi, o.march_steps, o.seed, o.outer.value_or(data.bounds.wants_outer));
  RadianceField& f = m.field();
  AdamOptions ag;
  ag.lr = o.lr, ag.skip_zero_gradients = true;
  AdamOptions am = ag;
  am.skip_zero_gradients = false, am.l2 = o.l2;
  Adam grid_adam(f.grid().params().size(), ag), dens_adam(f.density_mlp().params().size(), am), col_adam(f.colour_mlp().params().size(), am);
  RadianceField::Gradients grads;
  grads.reset(f);
  grads.touched.clear();  // not tracked: the hash-grid Adam skips entries whose gradient is zero
  RadianceField::Batch batch;
  Rng rng(o.seed * 0x9E3779B97F4A7C15ull + 17);
  RayBatch rays;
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
      m.update_occupancy(step < 256 ? 1.0 : 0.5, rng.next(), o.threads);  // all cells at first, then half (as Instant-NGP)
    lap(phases.occupancy);
    // A batch of random pixels from random images, each over a random background.
    rays.clear(), gt.clear(), bgs.clear();
    for (int r = 0; r < o.batch_rays; ++r) {
      const std::size_t img = static_cast<std::size_t>(rng.next() % data.images.size());
      const Camera& cam = data.cameras[img];
      const Image& im = data.images[img];
      const int px = static_cast<int>(rng.next() % static_cast<std::uint64_t>(cam.width)), py = static_cast<int>(rng.next() % static_cast<std::uint64_t>(cam.height));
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
        composite_backward(sigma.data() + a, rgb.data() + 3 * a, rays.dt.data() + a, n, bg, c, g, 0.0f, d_sigma.data() + a, d_rgb.data() + 3 * a);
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
    if (o.inspect && o.inspect_interval > 0 && ((step + 1) % o.inspect_interval == 0 || step + 1 == o.steps)) o.inspect(step + 1, m);
  }
  return m;
}

SceneBox refine_box_from_density(const Dataset& data, const TrainOptions& options, int steps, const std::function<void(int)>& progress) {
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
  std::snprintf(msg, sizeof msg, "%s, refined by a %d-step warm-up to where density accumulated (%.1f %% of its cells)", data.bounds.rule.c_str(), steps,
                100 * g.occupied_fraction());
  b.reason = msg;
  return b;
}

}  // namespace sd
