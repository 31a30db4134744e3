// Rays, a short training run on a tiny rendered scene, rendering, checkpoints and their errors.
#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/bounds.h>
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>

#include "fixtures.h"
#include "tiny_scene.h"

using namespace sd;
using test::over;
using test::tiny_dataset;

TEST_CASE("camera rays go through pixel centres as the rasterizer projects them", "[radiance][nerf]") {
  Camera c;
  c.width = 64, c.height = 48, c.fx = 50, c.fy = 55, c.cx = 32, c.cy = 24;
  c.set_pose(Eigen::Vector3d(0.3, -0.2, -3), Eigen::Matrix3d::Identity());
  for (double u : {0.0, 10.0, 63.0})
    for (double v : {0.0, 20.0, 47.0}) {
      float o[3], d[3];
      camera_ray(c, u, v, o, d);
      const Eigen::Vector3d p = Eigen::Vector3d(o[0], o[1], o[2]) + 2.5 * Eigen::Vector3d(d[0], d[1], d[2]);
      const Eigen::Vector2d uv = c.project(p);
      CHECK(uv.x() == Approx(u).margin(1e-4));
      CHECK(uv.y() == Approx(v).margin(1e-4));
    }
}

TEST_CASE("a short training run raises held-out PSNR well above its start", "[radiance][nerf][slow]") {
  Dataset all = tiny_dataset(20, 32);
  Dataset train = all;
  train.cameras.pop_back(), train.images.pop_back();  // the last view is held out
  TrainOptions o;
  o.field.grid = {8, 2, 14, 4, 64};
  o.field.density_hidden = 32, o.field.colour_hidden = 32;
  o.steps = 300, o.batch_rays = 512, o.march_steps = 128, o.occupancy.resolution = 32;
  o.seed = 3;
  const Camera& held = all.cameras.back();
  const Image truth = over(all.images.back(), 1.0f);
  const NerfModel untrained(o.field, o.occupancy, all.box_lo, all.box_hi, o.march_steps, o.seed);
  const double before = psnr(untrained.render(held, {1, 1, 1}).rgb, truth);
  double last_loss = 0;
  o.progress = [&](int, double loss, double, std::size_t) { last_loss = loss; };
  const NerfModel m = train_nerf(train, o);
  const double after = psnr(m.render(held, {1, 1, 1}).rgb, truth);
  INFO("held-out PSNR " << before << " dB before, " << after << " dB after 300 steps; last batch loss " << last_loss);
  CHECK(after > before + 8);
  CHECK(after > 22);
  CHECK(m.occupancy().occupied_fraction() < 0.9);  // empty space was found
  // Deterministic for a seed, whatever the thread count (the first run used all cores).
  o.threads = 1;
  const NerfModel again = train_nerf(train, o);
  CHECK(again.field().grid().params() == m.field().grid().params());
  CHECK(again.field().colour_mlp().params() == m.field().colour_mlp().params());
  CHECK(again.occupancy().bits() == m.occupancy().bits());
}

TEST_CASE("off-centre data without a box: the camera box holds the content and trains as well as the true box",
          "[radiance][nerf][bounds][slow]") {
  const Eigen::Vector3f at(6, -3, 9);
  const float scale = 2.5f;
  Dataset all = tiny_dataset(20, 32, at, scale);
  Dataset boxed = all;
  boxed.cameras.pop_back(), boxed.images.pop_back();
  Dataset estimated = boxed;
  const SceneBox b = box_from_cameras(estimated.cameras, "tiny");
  estimated.box_lo = b.lo, estimated.box_hi = b.hi;
  // The content: the extent of the Gaussians' centres (tiny_dataset's) ± 2 standard deviations.
  const float lo[3] = {-0.4f, -0.4f, -0.4f}, hi[3] = {0.5f, 0.4f, 0.3f};
  for (int k = 0; k < 3; ++k) {
    CHECK(b.lo[static_cast<std::size_t>(k)] < at(k) + scale * (lo[k] - 2 * 0.18f));
    CHECK(b.hi[static_cast<std::size_t>(k)] > at(k) + scale * (hi[k] + 2 * 0.18f));
  }
  CHECK(share_of_rays_crossing(estimated, b.lo, b.hi, 1) == 1.0);
  TrainOptions o;
  o.field.grid = {8, 2, 14, 4, 64};
  o.field.density_hidden = 32, o.field.colour_hidden = 32;
  o.steps = 300, o.batch_rays = 512, o.march_steps = 128, o.occupancy.resolution = 32, o.seed = 5;
  const Image truth = over(all.images.back(), 1.0f);
  const double p_boxed = psnr(train_nerf(boxed, o).render(all.cameras.back(), {1, 1, 1}).rgb, truth);
  const double p_est = psnr(train_nerf(estimated, o).render(all.cameras.back(), {1, 1, 1}).rgb, truth);
  INFO("held out: " << p_boxed << " dB with the true box, " << p_est << " dB with the camera box [" << b.lo[0] << ", "
                    << b.hi[0] << "]");
  CHECK(p_boxed > 22);
  CHECK(p_est > p_boxed - 1);
}

TEST_CASE("an outer region learns a background far beyond the box instead of floaters inside it",
          "[radiance][nerf][bounds][slow]") {
  // An object in [−0.8, 0.8]³ and, 8 units away all round, a coloured backdrop; RGB views.
  Gaussians g;
  const int n_back = 600;
  g.resize(6 + n_back, 0);
  const float pos[6][3] = {{0, 0, 0},        {0.5f, 0, 0},        {-0.4f, 0.3f, 0.1f},
                           {0, -0.4f, 0.3f}, {0.1f, 0.4f, -0.4f}, {-0.3f, -0.3f, -0.3f}};
  for (int i = 0; i < 6 + n_back; ++i) {
    Eigen::Vector3f p;
    float size = 0.18f;
    if (i < 6) {
      p << pos[i][0], pos[i][1], pos[i][2];
    } else {
      const int k = i - 6;
      const float z = 1 - 2 * (k + 0.5f) / n_back, r = std::sqrt(1 - z * z), phi = 2.399963f * k;
      p = 8 * Eigen::Vector3f(r * std::cos(phi), z, r * std::sin(phi));
      size = 0.9f;
    }
    g.means.row(i) = p.transpose();
    g.log_scales.row(i).setConstant(std::log(size));
    g.opacity_logits(i) = 3.0f;
    for (int c = 0; c < 3; ++c) g.sh(i, c) = static_cast<float>(std::sin(1.7 * i + 2.1 * c));
  }
  OrbitOptions oo;
  oo.count = 21, oo.width = oo.height = 32, oo.elevation_deg = 20;
  Dataset all;
  all.box_lo = {-1, -1, -1}, all.box_hi = {1, 1, 1};
  Rasterizer r;
  RenderResult out;
  RasterOptions ro;
  for (const Camera& c : orbit_cameras(g.means.topRows(6), oo)) {
    r.render(g, c, ro, out);
    Image im(32, 32, 3);
    for (std::size_t p = 0; p < im.data.size(); ++p) im.data[p] = std::min(1.0f, out.rgb[p]);
    all.cameras.push_back(c);
    all.images.push_back(std::move(im));
  }
  Dataset train = all;
  train.cameras.pop_back(), train.images.pop_back();
  TrainOptions o;
  o.field.grid = {8, 2, 14, 4, 64};
  o.field.density_hidden = 32, o.field.colour_hidden = 32;
  o.steps = 300, o.batch_rays = 512, o.march_steps = 128, o.occupancy.resolution = 32, o.seed = 2;
  o.outer = false;
  const NerfModel inside = train_nerf(train, o);
  o.outer = true;
  TrainOptions::Stats stats;
  o.stats = &stats;
  const NerfModel outer = train_nerf(train, o);
  CHECK(outer.outer());
  const double p_in = psnr(inside.render(all.cameras.back(), {0, 0, 0}).rgb, all.images.back());
  const double p_out = psnr(outer.render(all.cameras.back(), {0, 0, 0}).rgb, all.images.back());
  const double share = double(stats.samples_in_box) / double(stats.samples);
  INFO("held out: " << p_in << " dB in the box alone, " << p_out << " dB with the outer region; " << 100 * share
                    << " % of samples in the box");
  CHECK(p_out > p_in + 2);
  CHECK(share > 0.05);
  CHECK(share < 0.95);
  // The flag survives a checkpoint.
  test::TempDir d;
  outer.save(d / "o.ngp");
  const NerfModel back = NerfModel::load(d / "o.ngp");
  CHECK(back.outer());
  CHECK(psnr(back.render(all.cameras.back(), {0, 0, 0}).rgb, all.images.back()) == Approx(p_out).margin(1e-6));
}

TEST_CASE("checkpoints round-trip and corrupt ones are refused", "[radiance][nerf][errors]") {
  test::TempDir d;
  FieldConfig fc;
  fc.grid = {4, 2, 10, 4, 32};
  fc.density_hidden = 16, fc.colour_hidden = 16;
  NerfModel m(fc, {16, 0.95f, 0.01f}, {-1, -2, -1}, {1, 2, 3}, 64, 7);
  Rng rng(8);
  for (float& p : m.field().grid().params()) p = static_cast<float>(rng.normal());
  m.occupancy().update(m.field(), m.unit_step(), 1.0, 9);
  // The sizes computed without allocating are the ones the model allocated.
  const RadianceField::Sizes sizes = RadianceField::parameter_counts(fc);
  CHECK(sizes.grid == m.field().grid().params().size());
  CHECK(sizes.density == m.field().density_mlp().params().size());
  CHECK(sizes.colour == m.field().colour_mlp().params().size());
  TrainOptions to;
  to.field = fc, to.occupancy = {16, 0.95f, 0.01f}, to.batch_rays = 100, to.march_steps = 64;
  const TrainingMemory need = training_memory(to, 1000);
  CHECK(need.model > 16.0 * double(sizes.grid + sizes.density + sizes.colour));
  CHECK(need.images == 16000.0);
  CHECK(need.batch > 100.0 * 64 * 4 * 16);
  m.save(d / "m.ngp");
  const NerfModel r = NerfModel::load(d / "m.ngp");
  CHECK(r.field().grid().params() == m.field().grid().params());
  CHECK(r.field().density_mlp().params() == m.field().density_mlp().params());
  CHECK(r.field().colour_mlp().params() == m.field().colour_mlp().params());
  CHECK(r.occupancy().bits() == m.occupancy().bits());
  CHECK(r.box_hi()[2] == 3.0f);
  CHECK(r.march_steps() == 64);
  const std::string bytes = read_text_file(d / "m.ngp");
  {
    // Densities are per unit-cube length: a sample's dt is the unit-cube step √3/64 here. A
    // version-2 file (densities per world length) loads with dt the world step |hi − lo|/64 = 6/64.
    m.occupancy().fill();
    m.save(d / "v3.ngp");
    std::string v2 = read_text_file(d / "v3.ngp");
    const std::uint32_t version = 2;
    std::memcpy(&v2[8], &version, 4);
    const std::uint32_t crc = crc32(v2.data(), 128);  // the header, checked by the trailer after the blocks
    std::memcpy(&v2[v2.size() - 28], &crc, 4);
    write_file_atomic(d / "v2.ngp", v2);
    const float o[3] = {0, 0, -5}, dir[3] = {0, 0, 1};
    float x[3 * 512], t[512], dt[512];
    REQUIRE(NerfModel::load(d / "v3.ngp").march(o, dir, 0.5f, 512, x, t, dt) > 10);
    CHECK(dt[0] == Approx(std::sqrt(3.0) / 64));
    REQUIRE(NerfModel::load(d / "v2.ngp").march(o, dir, 0.5f, 512, x, t, dt) > 10);
    CHECK(dt[0] == Approx(6.0 / 64));
    CHECK(t[1] - t[0] == Approx(6.0 / 64));
  }
  write_file_atomic(d / "short.ngp", bytes.substr(0, bytes.size() - 10));
  CHECK_THROWS_WITH(NerfModel::load(d / "short.ngp"),
                    Catch::Contains("short.ngp") && Catch::Contains("truncated or corrupt"));
  std::string bad = bytes;
  bad[1] = 'X';
  write_file_atomic(d / "magic.ngp", bad);
  CHECK_THROWS_WITH(NerfModel::load(d / "magic.ngp"), Catch::Contains("wrong magic"));
  bad = bytes;
  bad[8] = 7;
  write_file_atomic(d / "version.ngp", bad);
  CHECK_THROWS_WITH(NerfModel::load(d / "version.ngp"), Catch::Contains("version 7"));
  bad = bytes;
  bad[16] = 99;  // levels
  write_file_atomic(d / "config.ngp", bad);
  CHECK_THROWS_WITH(NerfModel::load(d / "config.ngp"), Catch::Contains("corrupt"));
  // The largest configuration the header allows, with the file's own (small) block sizes: refused
  // from the sizes it implies, before allocating them (16 GiB of hash grid, 0.6 GiB of occupancy).
  {
    bad = bytes;
    auto put = [&](std::size_t at, std::int32_t v) { std::memcpy(&bad[at], &v, 4); };
    put(16, 32), put(20, 8), put(24, 24), put(32, 1 << 20), put(52, 512);
    write_file_atomic(d / "huge.ngp", bad);
    CHECK_THROWS_WITH(NerfModel::load(d / "huge.ngp"),
                      Catch::Contains("huge.ngp") && Catch::Contains("do not match its configuration"));
    bad = bytes;
    put(56, 3);  // march steps
    write_file_atomic(d / "march.ngp", bad);
    CHECK_THROWS_WITH(NerfModel::load(d / "march.ngp"),
                      Catch::Contains("march.ngp") && Catch::Contains("march steps 3"));
    bad = bytes;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(&bad[72], &nan, 4);  // the box's first lo coordinate
    write_file_atomic(d / "box.ngp", bad);
    CHECK_THROWS_WITH(NerfModel::load(d / "box.ngp"), Catch::Contains("box.ngp") && Catch::Contains("scene box"));
  }
  write_file_atomic(d / "tiny.ngp", "SD");
  CHECK_THROWS_WITH(NerfModel::load(d / "tiny.ngp"), Catch::Contains("too short"));
  // A single flipped bit anywhere is caught: in the header's box (no size field), and in each
  // block (the first byte of every block, and the last byte of the file's data).
  const std::size_t header = 128, trailer = 32;
  const std::size_t grid = 4 * m.field().grid().params().size(), dens = 4 * m.field().density_mlp().params().size();
  const std::size_t col = 4 * m.field().colour_mlp().params().size(), cells = m.occupancy().values().size();
  REQUIRE(bytes.size() == header + grid + dens + col + 5 * cells + trailer);
  const std::vector<std::pair<std::size_t, const char*>> flips = {{84, "header"},  // the box's first hi coordinate
                                                                  {header + 3, "hash grid"},
                                                                  {header + grid, "density network"},
                                                                  {header + grid + dens + 1, "colour network"},
                                                                  {header + grid + dens + col + 2, "occupancy values"},
                                                                  {bytes.size() - trailer - 1, "occupancy bits"}};
  for (const auto& [at, block] : flips) {
    INFO(block << " at byte " << at);
    bad = bytes;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    write_file_atomic(d / "flipped.ngp", bad);
    CHECK_THROWS_WITH(NerfModel::load(d / "flipped.ngp"),
                      Catch::Contains("flipped.ngp: corrupt checkpoint: the " + std::string(block)));
  }
  // A version-1 checkpoint (before the checksums) still loads, unchecked.
  std::string v1 = bytes.substr(0, bytes.size() - trailer);
  v1[8] = 1;
  write_file_atomic(d / "v1.ngp", v1);
  CHECK(NerfModel::load(d / "v1.ngp").field().grid().params() == m.field().grid().params());
}
