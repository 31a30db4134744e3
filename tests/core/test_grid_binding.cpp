// The warp-grid binding against the exact per-point binding: interpolated maps within the
// tolerance, affine edits and the identity exact, the exact fallback at the cage and outside.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/grid_binding.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "fixtures.h"

using namespace sd;

namespace {

struct Setup {
  Mesh cage = test::sphere_cage(0.3);
  MvcEvaluator mvc{cage};
  Eigen::MatrixX3d points;
  explicit Setup(int n) {
    Rng rng(11);
    points.resize(n, 3);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      // Mostly well inside, some near the surface, every twentieth outside.
      const double r = i % 20 == 19 ? 1.3 : i % 7 == 6 ? 0.95 : 0.7 * std::cbrt(rng.uniform());
      points.row(i) = (r * d.normalized()).transpose();
    }
  }
  GridBinding grid(const GridBindingOptions& o = {}) const {
    const std::size_t nv = static_cast<std::size_t>(cage.V.rows());
    return GridBinding::bind(
        cage.V, nv, points,
        [&](const Eigen::Vector3d& x, double* w) {
          thread_local MvcEvaluator::Scratch s;
          return mvc.evaluate(x, w, nullptr, s, true);
        },
        [&](const Eigen::Ref<const Eigen::MatrixX3d>& p) { return CageBinding::bind(mvc, p); }, {}, o);
  }
};

// A smooth edit: a 40° twist about y growing along y, and a bulge.
Eigen::MatrixX3d edited(const Eigen::MatrixX3d& V) {
  Eigen::MatrixX3d T = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::Vector3d p = V.row(i).transpose();
    const Eigen::Vector3d q = Eigen::AngleAxisd(0.35 * p.y(), Eigen::Vector3d::UnitY()) * p;
    T.row(i) = (q * (1 + 0.1 * p.x())).transpose();
  }
  return T;
}

}  // namespace

TEST_CASE("grid binding: interpolated where the map is smooth, within the tolerance of the exact binding",
          "[core][coords][grid]") {
  const Setup s(4000);
  GridBindingOptions o;
  o.cells = 24;
  o.max_node_share = 1e9;  // a small test scene: the grid even where it costs more than exact
  const GridBinding g = s.grid(o);
  const CageBinding exact = CageBinding::bind(s.mvc, s.points);
  const GridBindingStats& st = g.stats();
  INFO("interpolated " << st.points_interpolated << ", exact " << st.points_exact << ", nodes " << st.nodes);
  CHECK(st.points_interpolated + st.points_exact == 4000);
  CHECK(st.points_interpolated > 1500);  // the inner ball
  CHECK(st.max_position_error <= o.position_tolerance);
  CHECK(st.max_jacobian_error <= o.jacobian_tolerance);
  const Eigen::MatrixX3d delta = edited(s.cage.V) - s.cage.V;
  const GridBinding::Prepared p = g.prepare(delta);
  const double diag = (s.cage.V.colwise().maxCoeff() - s.cage.V.colwise().minCoeff()).norm();
  double worst_pos = 0, worst_jac = 0;
  for (Eigen::Index i = 0; i < s.points.rows(); ++i) {
    const Eigen::Vector3d x = s.points.row(i).transpose();
    Eigen::Vector3d a, b;
    Eigen::Matrix3d Ja, Jb;
    g.map(p, i, x, a, &Ja);
    exact.map(i, x, delta, b, &Jb);
    CHECK(g.inside(i) == exact.inside(i));
    worst_pos = std::max(worst_pos, (a - b).norm() / diag);
    worst_jac = std::max(worst_jac, (Ja - Jb).norm() / Jb.norm());
  }
  // The tolerance is checked at cell centres for the probe twists; elsewhere and for this edit a
  // small factor is allowed.
  CHECK(worst_pos < 3 * o.position_tolerance);
  CHECK(worst_jac < 3 * o.jacobian_tolerance);
}

TEST_CASE("grid binding: points near the cage and outside it keep exact coordinates", "[core][coords][grid]") {
  const Setup s(2000);
  GridBindingOptions o;
  o.cells = 24;
  o.max_node_share = 1e9;  // a small test scene: the grid even where it costs more than exact
  const GridBinding g = s.grid(o);
  const CageBinding exact = CageBinding::bind(s.mvc, s.points);
  const Eigen::MatrixX3d delta = edited(s.cage.V) - s.cage.V;
  const GridBinding::Prepared p = g.prepare(delta);
  std::size_t near = 0;
  for (Eigen::Index i = 0; i < s.points.rows(); ++i) {
    const double r = s.points.row(i).norm();
    if (r < 0.9) continue;
    ++near;
    // Within the spline's reach of the cage (2.5 cells of ~0.1) or outside: bound exactly, so the
    // map is the exact binding's to float rounding.
    const Eigen::Vector3d x = s.points.row(i).transpose();
    Eigen::Vector3d a, b;
    Eigen::Matrix3d Ja, Jb;
    g.map(p, i, x, a, &Ja);
    exact.map(i, x, delta, b, &Jb);
    CHECK((a - b).norm() < 1e-12);
    CHECK((Ja - Jb).norm() < 1e-12);
  }
  CHECK(near > 300);
}

TEST_CASE("grid binding: affine edits exact, the identity to the bit", "[core][coords][grid]") {
  const Setup s(2000);
  GridBindingOptions o;
  o.cells = 20;
  o.max_node_share = 1e9;
  const GridBinding g = s.grid(o);
  REQUIRE(g.stats().points_interpolated > 500);
  Eigen::Matrix3d A;
  A << 1.1, 0.2, 0, -0.1, 0.9, 0.3, 0.05, 0, 1.2;
  const Eigen::Vector3d t(0.3, -0.2, 0.5);
  const Eigen::MatrixX3d moved = (s.cage.V * A.transpose()).rowwise() + t.transpose();
  const GridBinding::Prepared affine = g.prepare(moved - s.cage.V);
  const GridBinding::Prepared identity = g.prepare(Eigen::MatrixX3d::Zero(s.cage.V.rows(), 3));
  for (Eigen::Index i = 0; i < s.points.rows(); ++i) {
    if (g.inside(i) < 0.5f) continue;  // mean value coordinates reproduce affine maps inside and out
    const Eigen::Vector3d x = s.points.row(i).transpose();
    Eigen::Vector3d y;
    Eigen::Matrix3d J;
    g.map(affine, i, x, y, &J);
    CHECK((y - (A * x + t)).norm() < 1e-6 * 3.5);
    CHECK((J - A).norm() < 1e-5);
    g.map(identity, i, x, y, &J);
    CHECK(y == x);
    CHECK(J == Eigen::Matrix3d::Identity());
  }
}

TEST_CASE("grid binding: map_batch gives map's bits; update equals prepare; the cache file round trip",
          "[core][coords][grid]") {
  const Setup s(3000);
  GridBindingOptions o;
  o.cells = 24;
  o.max_node_share = 1e9;
  const GridBinding g = s.grid(o);
  REQUIRE(g.stats().points_exact > 0);  // both kinds of points below
  const Eigen::MatrixX3d delta = edited(s.cage.V) - s.cage.V;
  const GridBinding::Prepared p = g.prepare(delta);
  const Eigen::Index n = s.points.rows();
  std::vector<Eigen::Index> idx(static_cast<std::size_t>(n));
  std::vector<Eigen::Vector3d> x(static_cast<std::size_t>(n)), y(static_cast<std::size_t>(n));
  std::vector<Eigen::Matrix3d> J(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i)
    idx[static_cast<std::size_t>(i)] = i, x[static_cast<std::size_t>(i)] = s.points.row(i);
  g.map_batch(p, idx.data(), idx.size(), x.data(), y.data(), J.data());
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Vector3d a;
    Eigen::Matrix3d Ja;
    g.map(p, i, x[static_cast<std::size_t>(i)], a, &Ja);
    CHECK(a == y[static_cast<std::size_t>(i)]);
    CHECK(Ja == J[static_cast<std::size_t>(i)]);
  }
  // A few rows changed, through update: the node displacements of a full prepare, to rounding.
  GridBinding::Prepared q = g.prepare(Eigen::MatrixX3d::Zero(s.cage.V.rows(), 3));
  Eigen::MatrixX3d moved = Eigen::MatrixX3d::Zero(s.cage.V.rows(), 3);
  for (int j : {1, 5, 9}) moved.row(j) = delta.row(j);
  CHECK(g.update(q, moved) == 3);
  const GridBinding::Prepared full = g.prepare(moved);
  double worst = 0, scale = 0;
  REQUIRE(full.d.size() == q.d.size());
  for (std::size_t k = 0; k < full.d.size(); ++k)
    worst = std::max(worst, std::abs(q.d[k] - full.d[k])), scale = std::max(scale, std::abs(full.d[k]));
  CHECK(worst <= 1e-12 * scale);
  // ... and the exactly bound points' sums.
  worst = 0, scale = 0;
  REQUIRE(full.exact.size() == q.exact.size());
  for (std::size_t k = 0; k < full.exact.size(); ++k)
    worst = std::max(worst, std::abs(q.exact[k] - full.exact[k])), scale = std::max(scale, std::abs(full.exact[k]));
  CHECK(worst <= 1e-12 * std::max(scale, 1.0));
  CHECK(g.update(q, moved) == 0);
  // Saved and read back: the same map to the bit; refused for another key, other options, a
  // truncated or a corrupted file, each naming the file.
  test::TempDir d;
  const BindingKey key{static_cast<std::uint64_t>(n), static_cast<std::uint64_t>(s.cage.V.rows()), 17, 23};
  g.save(d / "g.bind", key, o);
  const GridBinding back = GridBinding::load(d / "g.bind", key, o);
  CHECK(back.stats().points_interpolated == g.stats().points_interpolated);
  CHECK(back.stats().nodes == g.stats().nodes);
  const GridBinding::Prepared pb = back.prepare(delta);
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Vector3d a, b;
    Eigen::Matrix3d Ja, Jb;
    g.map(p, i, x[static_cast<std::size_t>(i)], a, &Ja);
    back.map(pb, i, x[static_cast<std::size_t>(i)], b, &Jb);
    CHECK(a == b);
    CHECK(Ja == Jb);
    CHECK(g.inside(i) == back.inside(i));
  }
  BindingKey other = key;
  other.points_fingerprint = 18;
  CHECK_THROWS_WITH(GridBinding::load(d / "g.bind", other, o), Catch::Contains("other points"));
  other = key;
  other.cage_fingerprint = 24;
  CHECK_THROWS_WITH(GridBinding::load(d / "g.bind", other, o), Catch::Contains("another rest cage"));
  GridBindingOptions finer = o;
  finer.cells = 25;
  CHECK_THROWS_WITH(GridBinding::load(d / "g.bind", key, finer), Catch::Contains("other grid options"));
  const std::string bytes = test::read_bytes(d / "g.bind");
  test::write_text(d / "cut.bind", bytes.substr(0, bytes.size() - 100));
  CHECK_THROWS_WITH(GridBinding::load(d / "cut.bind", key, o),
                    Catch::Contains("cut.bind") && Catch::Contains("truncated"));
  for (const std::size_t at : {std::size_t(40), std::size_t(300), bytes.size() - 300}) {
    std::string bad = bytes;
    bad[at] = static_cast<char>(bad[at] ^ 0x04);
    test::write_text(d / "bad.bind", bad);
    CHECK_THROWS_WITH(GridBinding::load(d / "bad.bind", key, o),
                      Catch::Contains("bad.bind") && Catch::Contains("checksum"));
  }
}
