// Nested-cage edits on a radiance field: samples pulled back through the inverse maps, view
// directions turned, vacated space empty, the edited occupancy grid; an identity edit renders to
// the bit as no edit.
#include <sd/core/coords/nested.h>
#include <sd/core/error.h>
#include <sd/core/image/metrics.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/camera.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "fixtures.h"
#include "tiny_scene.h"

using namespace sd;

namespace {
// A small untrained model over [−1, 1]³ whose density is made uneven (random hash entries), so
// that renders and the occupancy grid have structure.
NerfModel small_model() {
  FieldConfig fc;
  fc.grid = {6, 2, 12, 4, 64};
  fc.density_hidden = 16, fc.colour_hidden = 16;
  NerfModel m(fc, {32, 0.95f, 0.01f}, {-1, -1, -1}, {1, 1, 1}, 128, 3);
  Rng rng(4);
  for (float& p : m.field().grid().params()) p = static_cast<float>(rng.normal() * 2);
  m.update_occupancy(1.0, 5);
  return m;
}
Camera view() {
  Camera c;
  c.width = c.height = 40;
  c.fx = c.fy = 50, c.cx = c.cy = 20;
  c.R = Eigen::Matrix3d::Identity();
  c.t = Eigen::Vector3d(0.1, -0.05, 3.0);  // world → camera: the scene 3 units ahead, down +z
  return c;
}
Mesh box(double a, double b) { return box_mesh(Eigen::Vector3d::Constant(a), Eigen::Vector3d::Constant(b)); }
}  // namespace

TEST_CASE("field warp: an identity edit renders to the bit as no edit", "[radiance][warp]") {
  const NerfModel m = small_model();
  for (const NestedMode mode : {NestedMode::Continuous, NestedMode::Discrete}) {
    NestedCageOptions o;
    o.mode = mode;
    std::vector<NestedCageMap> edits;
    edits.emplace_back(box(-0.4, 0.3), box(-0.4, 0.3).V, box(-0.8, 0.7), o);
    FieldWarp warp(std::move(edits));
    std::size_t left = 1;
    const OccupancyGrid occ = edited_occupancy(m, warp, &left);
    CHECK(occ.bits() == m.occupancy().bits());
    CHECK(left == 0);
    const NerfModel::Render plain = m.render(view(), {1, 1, 1}), edited = m.render(view(), {1, 1, 1}, 0, &warp, &occ);
    CHECK(plain.samples > 1000);
    CHECK(edited.rgb.data == plain.rgb.data);
    CHECK(edited.alpha == plain.alpha);
    CHECK(warp.stats(0).pulled > 100);
    CHECK(warp.stats(0).moved == 0);
    // The same through the precomputed grid (--warp grid).
    InverseGridOptions go;
    go.resolution = 24;
    warp.use_grid(go, &m, &occ);
    const NerfModel::Render gridded = m.render(view(), {1, 1, 1}, 0, &warp, &occ);
    CHECK(gridded.rgb.data == plain.rgb.data);
    CHECK(gridded.alpha == plain.alpha);
    CHECK(warp.stats(0).from_grid > 100);
    CHECK(warp.stats(0).moved == 0);
  }
}

TEST_CASE("field warp: a discrete translation looks the part up where it was and empties what it left",
          "[radiance][warp]") {
  const Mesh inner = box(-0.3, 0.3);
  Eigen::MatrixX3d target = inner.V;
  target.rowwise() += Eigen::RowVector3d(0.4, 0, 0);
  NestedCageOptions o;
  o.mode = NestedMode::Discrete;
  std::vector<NestedCageMap> edits;
  edits.emplace_back(inner, target, box(-0.9, 0.9), o);
  FieldWarp warp(std::move(edits));
  for (const bool grid : {false, true}) {
    INFO((grid ? "grid" : "exact"));
    if (grid) {
      InverseGridOptions go;
      go.resolution = 30;
      warp.use_grid(go);
    }
    Rng rng(9);
    int inside = 0, vacated = 0, same = 0;
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector3d y(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
      const FieldWarp::Pulled p = warp.pull(y);
      const bool in_target =
          (y.array() > Eigen::Array3d(0.1, -0.3, -0.3)).all() && (y.array() < Eigen::Array3d(0.7, 0.3, 0.3)).all();
      const bool in_rest = (y.array().abs() < 0.3).all();
      if (in_target) {
        ++inside;
        CHECK(!p.empty);
        CHECK((p.x - (y - Eigen::Vector3d(0.4, 0, 0))).norm() <
              (grid ? 1e-6 : 1e-9));                                // (the grid keeps offsets in float)
        CHECK((p.Rt - Eigen::Matrix3d::Identity()).norm() < 1e-9);  // a translation turns nothing
      } else if (in_rest) {
        ++vacated;
        CHECK(p.empty);
      } else {
        ++same;
        CHECK(!p.empty);
        CHECK(p.x == y);
      }
    }
    CHECK(inside > 5);
    CHECK(vacated > 3);
    CHECK(same > 200);
  }
  CHECK(warp.stats(0).from_grid > 100);
}

TEST_CASE("field warp: a turned part turns the view directions and moves its occupied cells", "[radiance][warp]") {
  const NerfModel m = small_model();
  const Mesh inner = box(-0.35, 0.35);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(25 * M_PI / 180, Eigen::Vector3d(1, 2, 0).normalized()).toRotationMatrix();
  const Eigen::MatrixX3d target = inner.V * R.transpose();
  std::vector<NestedCageMap> edits;
  edits.emplace_back(inner, target, box(-0.95, 0.95), NestedCageOptions{});
  const FieldWarp warp(std::move(edits));
  // Inside the turned part (well inside: the turn maps the box onto itself near its centre), the
  // canonical point is Rᵀy and directions turn back by Rᵀ.
  for (const Eigen::Vector3d& y : {Eigen::Vector3d(0.1, 0.05, -0.1), Eigen::Vector3d(-0.15, 0.1, 0.05)}) {
    const FieldWarp::Pulled p = warp.pull(y);
    CHECK((p.x - R.transpose() * y).norm() < 1e-8);
    CHECK((p.Rt - R.transpose()).norm() < 1e-6);
  }
  // Every occupied canonical cell well inside the part shows up at its turned place.
  const OccupancyGrid occ = edited_occupancy(m, warp);
  const int r = occ.resolution();
  int checked = 0;
  for (int k = 0; k < r; ++k)
    for (int j = 0; j < r; ++j)
      for (int i = 0; i < r; ++i) {
        const Eigen::Vector3d c = (Eigen::Vector3d(i, j, k).array() + 0.5) / r * 2 - 1;
        if ((c.array().abs() > 0.2).any() || !m.occupancy().occupied_cell(i, j, k)) continue;
        const Eigen::Vector3d t = R * c;
        const Eigen::Vector3d u = (t.array() + 1) / 2 * r;
        CHECK(occ.occupied_cell(static_cast<int>(u(0)), static_cast<int>(u(1)), static_cast<int>(u(2))));
        ++checked;
      }
  CHECK(checked > 10);
  // Content pushed out of the field's box is counted (the renderer marches the box only).
  {
    std::size_t left = 0;
    edited_occupancy(m, warp, &left);
    CHECK(left == 0);
    NestedCageOptions d;
    d.mode = NestedMode::Discrete;
    Eigen::MatrixX3d away = box(-0.3, 0.3).V;
    away.rowwise() += Eigen::RowVector3d(0.9, 0, 0);
    std::vector<NestedCageMap> out;
    out.emplace_back(box(-0.3, 0.3), away, box(-2, 2), d);
    const FieldWarp beyond(std::move(out));
    edited_occupancy(m, beyond, &left);
    CHECK(left > 0);
  }
  // A model with an outer region (scene contraction) is edited inside its scene box, where its
  // cells map to world linearly over twice the box: the same cells show up turned; an identity
  // edit renders to the bit as none; an outer cage reaching beyond the box is refused.
  NerfModel o(m.field().config(), m.occupancy().options(), {-1, -1, -1}, {1, 1, 1}, 64, 1, true);
  Rng rng(4);
  for (float& p : o.field().grid().params()) p = static_cast<float>(rng.normal() * 2);
  o.update_occupancy(1.0, 5);
  const OccupancyGrid occ_o = edited_occupancy(o, warp);
  const int ro = occ_o.resolution();
  int checked_o = 0;
  for (int k = 0; k < ro; ++k)
    for (int j = 0; j < ro; ++j)
      for (int i = 0; i < ro; ++i) {
        const Eigen::Vector3d c = (Eigen::Vector3d(i, j, k).array() + 0.5) / ro * 4 - 2;
        if ((c.array().abs() > 0.2).any() || !o.occupancy().occupied_cell(i, j, k)) continue;
        const Eigen::Vector3d u = ((R * c).array() + 2) / 4 * ro;
        CHECK(occ_o.occupied_cell(static_cast<int>(u(0)), static_cast<int>(u(1)), static_cast<int>(u(2))));
        ++checked_o;
      }
  CHECK(checked_o > 3);
  std::vector<NestedCageMap> still;
  still.emplace_back(box(-0.4, 0.3), box(-0.4, 0.3).V, box(-0.8, 0.7), NestedCageOptions{});
  const FieldWarp none(std::move(still));
  const OccupancyGrid occ_none = edited_occupancy(o, none);
  CHECK(occ_none.bits() == o.occupancy().bits());
  const NerfModel::Render plain = o.render(view(), {1, 1, 1}),
                          edited = o.render(view(), {1, 1, 1}, 0, &none, &occ_none);
  CHECK(plain.samples > 1000);
  CHECK(edited.rgb.data == plain.rgb.data);
  CHECK(none.stats(0).pulled > 100);
  const NerfModel::Render turned = o.render(view(), {1, 1, 1}, 0, &warp, &occ_o);
  CHECK(turned.rgb.data != plain.rgb.data);
  std::vector<NestedCageMap> wide;
  wide.emplace_back(box(-0.35, 0.35), target, box(-1.5, 1.5), NestedCageOptions{});
  const FieldWarp beyond(std::move(wide));
  CHECK_THROWS_WITH(edited_occupancy(o, beyond),
                    Catch::Contains("edit.outer: the outer cage reaches beyond the field's scene box"));
}

TEST_CASE("field warp: turning the whole scene renders like the original seen from the counter-turned camera",
          "[radiance][warp][slow]") {
  // A field trained on the tiny scene (content within radius ~0.6 of the origin); an inner
  // sphere cage of radius 0.95 around it turned 30° about y, the outer cage far away: the view
  // directions must turn too: 37–38 dB with them turned, 27 dB without (measured).
  Dataset data = test::tiny_dataset(24, 32);
  TrainOptions o;
  o.field.grid = {8, 2, 14, 4, 64};
  o.field.density_hidden = 32, o.field.colour_hidden = 32;
  o.steps = 300, o.batch_rays = 512, o.march_steps = 128, o.occupancy.resolution = 32, o.seed = 3;
  NerfModel m = train_nerf(data, o);
  // Strongly view-dependent colour: the colour network's weights on SH bands 1–3 of the view
  // direction ×8, so that a render with unturned directions differs clearly.
  {
    Mlp& c = m.field().colour_mlp();
    const int in = c.inputs(), G = m.field().config().geometry_features;
    for (int h = 0; h < c.widths()[1]; ++h)
      for (int k = G + 1; k < in; ++k) c.params()[static_cast<std::size_t>(h * in + k)] *= 8;
  }
  Mesh inner = test::sphere_cage(0.3);
  inner.V *= 0.95;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  std::vector<NestedCageMap> edits;
  edits.emplace_back(inner, Eigen::MatrixX3d(inner.V * R.transpose()), box(-3, 3), NestedCageOptions{});
  const FieldWarp warp(std::move(edits));
  const OccupancyGrid occ = edited_occupancy(m, warp);
  for (std::size_t v : {std::size_t(0), std::size_t(7)}) {
    const Camera& cam = data.cameras[v];
    // Seeing the turned scene from cam = seeing the original from the camera turned by Rᵀ.
    Camera back = cam;
    back.set_pose(R.transpose() * cam.centre(), R.transpose() * cam.camera_to_world());
    const Image edited = m.render(cam, {1, 1, 1}, 0, &warp, &occ).rgb, plain = m.render(back, {1, 1, 1}).rgb;
    const double p = psnr(edited, plain);
    INFO("view " << v << ": PSNR " << p << " dB between the edited render and the counter-turned one");
    CHECK(p >= 35);
  }
  CHECK(warp.stats(0).moved > 1000);
  CHECK(warp.stats(0).non_converged == 0);
}

TEST_CASE(
    "field warp: a discrete move of a constant-density sphere shows the moved sphere's opacity and nothing where it "
    "was",
    "[radiance][warp]") {
  // The analytic field σ = 4 inside the sphere |x| < 0.3; its inner cage a box around it, moved
  // by (0.5, 0, 0). Rays along z through a 32×32 grid: the opacity of the edited field (samples
  // pulled back through the warp, vacated ones empty) against 1 − exp(−σ · chord) of the moved
  // sphere, exact and through the grid.
  const double radius = 0.3, sigma = 4, step = 0.004;
  const Eigen::Vector3d by(0.5, 0, 0);
  const Mesh inner = box(-0.35, 0.35);
  Eigen::MatrixX3d target = inner.V;
  target.rowwise() += by.transpose();
  NestedCageOptions o;
  o.mode = NestedMode::Discrete;
  std::vector<NestedCageMap> edits;
  edits.emplace_back(inner, target, box(-1.5, 1.5), o);
  FieldWarp warp(std::move(edits));
  for (const bool grid : {false, true}) {
    INFO((grid ? "grid" : "exact"));
    if (grid) {
      InverseGridOptions go;
      go.resolution = 48;
      warp.use_grid(go);
    }
    double worst = 0, sum = 0, seen_old = 0;
    int covered = 0;
    for (int py = 0; py < 32; ++py)
      for (int px = 0; px < 32; ++px) {
        const double x = -0.5 + 1.5 * (px + 0.5) / 32, y = -0.5 + (py + 0.5) / 32;
        double depth = 0;
        for (double z = -1 + 0.5 * step; z < 1; z += step) {
          const FieldWarp::Pulled p = warp.pull(Eigen::Vector3d(x, y, z));
          if (!p.empty && p.x.norm() < radius) depth += sigma * step;
        }
        const double d2 = radius * radius - ((x - by.x()) * (x - by.x()) + y * y);
        const double want = d2 > 0 ? 1 - std::exp(-sigma * 2 * std::sqrt(d2)) : 0.0;
        const double got = 1 - std::exp(-depth);
        worst = std::max(worst, std::abs(got - want)), sum += std::abs(got - want);
        covered += want > 0.1;
        if (x * x + y * y < radius * radius && d2 <= 0)
          seen_old = std::max(seen_old, got);  // where the sphere was: empty now
      }
    INFO("opacity error: max " << worst << ", mean " << sum / 1024 << "; left behind " << seen_old);
    CHECK(covered > 50);
    CHECK(worst < 2 * sigma * step);  // one sample at each end of a chord
    CHECK(sum / 1024 < 0.005);
    CHECK(seen_old == 0);
  }
}
