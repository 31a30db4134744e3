// Nested-cage edits (inner/outer cages): the forward map, its inverse by Newton, continuity
// across both boundaries, discrete mode's vacated space, identity edits, and the errors.
#include <sd/core/coords/nested.h>
#include <sd/core/coords/rotation.h>
#include <sd/core/error.h>
#include <sd/core/rng.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>

#include "fixtures.h"

using namespace sd;

namespace {
// A sphere of radius 0.5 at the origin (a few hundred faces) inside the box [−1.5, 1.5]³; the edit
// turns it 12° about z and moves it by (0.15, 0.05, −0.03): still well inside the box, and mild
// enough for the continuous map to stay one-to-one (30° and 0.27 fold the shell next to the
// sphere, det J < 0: mean value coordinates interpolate the shear over a thin layer).
struct Setup {
  Mesh inner = test::sphere_cage(0.3),
       outer = box_mesh(Eigen::Vector3d::Constant(-1.5), Eigen::Vector3d::Constant(1.5));
  Eigen::MatrixX3d target;
  Setup() {
    inner.V *= 0.5;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(12 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    target = (inner.V * R.transpose()).rowwise() + Eigen::RowVector3d(0.15, 0.05, -0.03);
  }
};
Eigen::Vector3d random_point(Rng& rng, double half) {
  return Eigen::Vector3d(rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(-half, half));
}
}  // namespace

TEST_CASE("nested cages: f(g(y)) = y and g(f(x)) = x, continuous and discrete, mean value and Green",
          "[core][coords][nested]") {
  const Setup s;
  const NestedMode mode = GENERATE(NestedMode::Continuous, NestedMode::Discrete);
  const Coords coords = GENERATE(Coords::Mvc, Coords::Green);
  NestedCageOptions o;
  o.mode = mode, o.coords = coords;
  const NestedCageMap map(s.inner, s.target, s.outer, o);
  INFO((mode == NestedMode::Continuous ? "continuous" : "discrete")
       << ", " << (coords == Coords::Mvc ? "mvc" : "green"));
  const double tol = 1e-6 * map.scale();
  Rng rng(5);
  int regions[3] = {0, 0, 0}, vacated = 0, moved = 0, gaps = 0;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d x = random_point(rng, k % 3 == 0 ? 1.7 : 0.8);  // many near the part
    const NestedCageMap::Region r = map.region(x);
    ++regions[static_cast<int>(r)];
    Eigen::Matrix3d J;
    const Eigen::Vector3d y = map.forward(x, &J);
    if ((y - x).norm() > 1e-3) ++moved;
    REQUIRE(J.determinant() > 0);  // one-to-one here (the premise of the round trips)
    // g(f(x)) = x wherever f is one-to-one: everywhere in continuous mode; in discrete mode for
    // the part and for the rest outside the edited part (which covers what was there).
    const NestedCageMap::Inverse back = map.inverse(y);
    const bool green_layer = mode == NestedMode::Continuous && coords == Coords::Green &&
                             std::abs((y - Eigen::Vector3d(0.15, 0.05, -0.03)).norm() - 0.5) < 0.15;
    if (green_layer && (back.x - x).norm() >= tol) {
      ++gaps;  // covered twice there (see below)
    } else if (mode == NestedMode::Continuous || r == NestedCageMap::Region::Inner ||
               back.region != NestedCageMap::Region::Inner) {
      INFO("x " << x.transpose() << " in region " << static_cast<int>(r) << ", f(x) " << y.transpose() << ": back "
                << back.x.transpose() << " from region " << static_cast<int>(back.region) << " after "
                << back.iterations << " iterations");
      REQUIRE(back.converged);
      REQUIRE((back.x - x).norm() < tol);
    }
    // f(g(y)) = y for any y that is not vacated.
    const Eigen::Vector3d yy = random_point(rng, k % 3 == 0 ? 1.7 : 0.8);
    const NestedCageMap::Inverse g = map.inverse(yy);
    if (g.vacated) {
      ++vacated;
      CHECK(mode == NestedMode::Discrete);
      continue;
    }
    INFO("y " << yy.transpose() << ": g(y) " << g.x.transpose() << " from region " << static_cast<int>(g.region)
              << " (in region " << static_cast<int>(map.region(g.x)) << ") after " << g.iterations << " iterations");
    if (!g.converged && mode == NestedMode::Continuous && coords == Coords::Green) {
      // Green coordinates do not interpolate on the cage: the inner and shell maps disagree on the
      // inner boundary, so a thin layer along the edited part has no preimage. Only there.
      const double from_centre = (yy - Eigen::Vector3d(0.15, 0.05, -0.03)).norm();
      CHECK(from_centre > 0.35);
      CHECK(from_centre < 0.65);
      ++gaps;
      continue;
    }
    REQUIRE(g.converged);
    CHECK(g.iterations <= o.max_iterations);
    Eigen::Matrix3d Jf;
    REQUIRE((map.forward(g.x, &Jf) - yy).norm() < tol);
    if (map.region(g.x) == g.region)
      CHECK((g.J - Jf).norm() < 1e-9 * (1 + Jf.norm()));  // the Jacobian handed back is f's at g(y)
  }
  if (mode == NestedMode::Continuous && coords == Coords::Green)
    CHECK(gaps <= 30);  // of 600 round trips (14 measured)
  else
    CHECK(gaps == 0);
  CHECK(regions[0] > 10);  // outside
  CHECK(regions[2] > 12);  // inner
  if (mode == NestedMode::Continuous) CHECK(regions[1] > 30);
  CHECK(moved > 15);
  if (mode == NestedMode::Discrete) CHECK(vacated > 3);
}

TEST_CASE("nested cages: the continuous map is continuous across the inner and the outer boundary",
          "[core][coords][nested]") {
  const Setup s;
  const NestedCageMap map(s.inner, s.target, s.outer, {});
  Rng rng(6);
  for (const Mesh* cage : {&s.inner, &s.outer}) {
    for (int k = 0; k < 60; ++k) {
      // A point on a random face, and two points 1e-7 apart straddling it along the normal.
      const Eigen::Index f = static_cast<Eigen::Index>(rng.next() % static_cast<std::uint64_t>(cage->F.rows()));
      const Eigen::Vector3d a = cage->V.row(cage->F(f, 0)), b = cage->V.row(cage->F(f, 1)),
                            c = cage->V.row(cage->F(f, 2));
      double u = rng.uniform(0.05, 0.9), v = rng.uniform(0.05, 0.9);
      if (u + v > 0.95) u = 0.95 - u * 0.5, v = 0.95 - u - 0.01;
      const Eigen::Vector3d p = a + u * (b - a) + v * (c - a), n = (b - a).cross(c - a).normalized();
      const Eigen::Vector3d in = p - 0.5e-7 * n, out = p + 0.5e-7 * n;
      REQUIRE(map.region(in) != map.region(out));
      CHECK((map.forward(in) - map.forward(out)).norm() <= 1e-5);
    }
  }
  // On the outer boundary the map is the identity, deep inside the part the edit itself.
  const Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  CHECK((map.forward(centre) - Eigen::Vector3d(0.15, 0.05, -0.03)).norm() < 1e-9);
}

TEST_CASE("nested cages: the Jacobian of f is its derivative", "[core][coords][nested]") {
  const Setup s;
  const NestedCageMap map(s.inner, s.target, s.outer, {});
  Rng rng(7);
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector3d x = random_point(rng, 1.2);
    Eigen::Matrix3d J;
    map.forward(x, &J);
    const double h = 1e-6;
    Eigen::Matrix3d fd;
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d p = x, m = x;
      p(a) += h, m(a) -= h;
      if (map.region(p) != map.region(x) || map.region(m) != map.region(x)) fd.setConstant(NAN);
      fd.col(a) = (map.forward(p) - map.forward(m)) / (2 * h);
    }
    if (!fd.allFinite()) continue;  // straddles a boundary (C⁰ there)
    CHECK((J - fd).norm() < 1e-5);
  }
}

TEST_CASE("nested cages: an identity edit moves nothing, to the bit; discrete mode vacates what the part left",
          "[core][coords][nested]") {
  const Setup s;
  for (const NestedMode mode : {NestedMode::Continuous, NestedMode::Discrete})
    for (const Coords coords : {Coords::Mvc, Coords::Green}) {
      NestedCageOptions o;
      o.mode = mode, o.coords = coords;
      const NestedCageMap id(s.inner, s.inner.V, s.outer, o);
      Rng rng(8);
      for (int k = 0; k < 50; ++k) {
        const Eigen::Vector3d x = random_point(rng, 1.6);
        Eigen::Matrix3d J;
        CHECK(id.forward(x, &J) == x);
        CHECK(J == Eigen::Matrix3d::Identity());
        const NestedCageMap::Inverse g = id.inverse(x);
        CHECK(g.x == x);
        CHECK(g.iterations == 0);
        CHECK(!g.vacated);
      }
    }
  NestedCageOptions o;
  o.mode = NestedMode::Discrete;
  const NestedCageMap d(s.inner, s.target, s.outer, o);
  // (−0.45, 0, 0) is inside the rest sphere, and outside the moved one (centre (0.15, 0.05, −0.03)).
  CHECK(d.inverse(Eigen::Vector3d(-0.45, 0, 0)).vacated);
  CHECK(!d.inverse(Eigen::Vector3d(1.2, 1.2, 1.2)).vacated);
  CHECK(d.forward(Eigen::Vector3d(1.0, -1.0, 0.7)) == Eigen::Vector3d(1.0, -1.0, 0.7));  // the shell stays
}

TEST_CASE("nested cages: the errors name the edit and the problem", "[core][coords][nested][errors]") {
  const Setup s;
  NestedCageOptions o;
  o.name = "edits[0]";
  auto message = [&](const Mesh& inner, const Eigen::MatrixX3d& target, const Mesh& outer) {
    try {
      NestedCageMap(inner, target, outer, o);
    } catch (const InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const Mesh small = box_mesh(Eigen::Vector3d::Constant(-0.3), Eigen::Vector3d::Constant(0.3));
  CHECK_THAT(message(s.inner, s.target, small),
             Catch::Contains("edits[0].outer: outer cage does not strictly contain the inner cage ("));
  CHECK_THAT(message(s.inner, s.target, small), Catch::Contains("vertices outside)"));
  // A box that cuts through the sphere without holding all of it... and one the edit leaves.
  Eigen::MatrixX3d far = s.inner.V.rowwise() + Eigen::RowVector3d(1.2, 0, 0);
  CHECK_THAT(message(s.inner, far, s.outer),
             Catch::Contains("edits[0].target: outer cage does not strictly contain the edited inner cage"));
  o.mode = NestedMode::Discrete;  // fine there: only the part moves
  CHECK(message(s.inner, far, s.outer) == "no error");
  CHECK_THAT(message(s.inner, s.target.topRows(10), s.outer), Catch::Contains("edits[0].target has 10 vertices"));
  Mesh open = s.inner;
  open.F.conservativeResize(open.F.rows() - 1, 3);
  CHECK_THAT(message(open, s.target, s.outer), Catch::Contains("edits[0].inner"));
  CHECK_THROWS_AS(box_mesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 1)), InvalidInput);
}

TEST_CASE("nested cages: the precomputed inverse grid agrees with the exact inverse", "[core][coords][nested][grid]") {
  const Setup s;
  const NestedMode mode = GENERATE(NestedMode::Continuous, NestedMode::Discrete);
  NestedCageOptions o;
  o.mode = mode;
  const NestedCageMap map(s.inner, s.target, s.outer, o);
  INFO((mode == NestedMode::Continuous ? "continuous" : "discrete"));
  InverseGridOptions go;
  go.resolution = 40, go.tolerance = 1e-4;
  go.needed = [](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    return lo.maxCoeff() < 0.9 && hi.minCoeff() > -0.9;
  };
  const NestedInverseGrid grid(map, go);
  const NestedInverseGrid::Stats& st = grid.stats();
  CHECK(st.nodes_unconverged == 0);
  CHECK(st.cells_needed < st.cells / 2);
  CHECK(st.cells_interpolated + st.cells_polished > st.cells_needed / 2);
  Rng rng(11);
  int answers[6] = {0, 0, 0, 0, 0, 0};
  double worst_interpolated = 0, worst_polished = 0, worst_solved = 0, worst_turn = 0;
  for (int k = 0; k < 4000; ++k) {
    const Eigen::Vector3d y = random_point(rng, k % 4 == 0 ? 1.7 : 0.85);
    const NestedInverseGrid::Lookup l = grid.lookup(y);
    ++answers[static_cast<int>(l.answer)];
    if (l.answer == NestedInverseGrid::Answer::Exact) continue;
    const NestedCageMap::Inverse e = map.inverse(y);
    INFO("y " << y.transpose() << ": answer " << static_cast<int>(l.answer) << ", grid " << l.x.transpose()
              << ", exact " << e.x.transpose());
    switch (l.answer) {
      case NestedInverseGrid::Answer::Unmoved:
        CHECK(!e.vacated);
        CHECK(e.x == y);
        CHECK(l.x == y);
        break;
      case NestedInverseGrid::Answer::Vacated:
        CHECK(e.vacated);
        break;
      default: {
        REQUIRE(e.converged);
        const double err = (l.x - e.x).norm() / map.scale();
        double& worst = l.answer == NestedInverseGrid::Answer::Moved      ? worst_interpolated
                        : l.answer == NestedInverseGrid::Answer::Polished ? worst_polished
                                                                          : worst_solved;
        worst = std::max(worst, err);
        // Next to the cages the region comes from point tests: the exact inverse's agrees.
        if (l.answer == NestedInverseGrid::Answer::Solved) CHECK(map.region(l.x) == e.region);
        const Eigen::AngleAxisd turn(
            Eigen::Matrix3d(l.Rt * polar_rotation(e.J)));  // Rᵀ·R: the identity when they agree
        worst_turn = std::max(worst_turn, std::abs(turn.angle()));
      }
    }
  }
  INFO("answers unmoved/vacated/interpolated/polished/solved/exact "
       << answers[0] << "/" << answers[1] << "/" << answers[2] << "/" << answers[3] << "/" << answers[4] << "/"
       << answers[5] << "; worst interpolated " << worst_interpolated << ", polished " << worst_polished << ", solved "
       << worst_solved << " (× scale), turn " << worst_turn << " rad");
  if (mode == NestedMode::Continuous)
    CHECK(answers[2] + answers[3] > 2000);  // most points near the part come from the grid
  else
    CHECK(answers[2] > 100);  // (discrete: the part, a tenth of the points)
  CHECK(answers[4] > 100);    // the points next to the cages
  CHECK(answers[5] < 1000);   // the points outside the mask
  CHECK(worst_interpolated < 2 * go.tolerance);
  CHECK(worst_polished < 0.1 * go.tolerance);
  CHECK(worst_solved < 0.5 * go.tolerance);
  CHECK(worst_turn < 0.005);  // (1.1e-3 measured)
  if (mode == NestedMode::Discrete) CHECK(answers[1] > 3);
  // An edit that moves nothing: every lookup is unmoved, to the bit.
  const NestedCageMap still(s.inner, s.inner.V, s.outer, o);
  const NestedInverseGrid none(still, go);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d y = random_point(rng, 1.6);
    const NestedInverseGrid::Lookup l = none.lookup(y);
    CHECK(l.answer == NestedInverseGrid::Answer::Unmoved);
    CHECK(l.x == y);
  }
}

TEST_CASE(
    "nested cages: a part turned about a pivot on its cage's end squeezes the shell there, and every sample still "
    "inverts",
    "[core][coords][nested]") {
  // A tail: a bar of a box with its end face at x = 0, turned 30° about the centre of that face
  // (a lift about its joint) inside a box twice its size; the shell next to the pivot is squeezed
  // to a few per cent of its volume. Newton on f alone stalls on the kink along the rest bar
  // there (found on the demo's tail lift); the inverse must still find the unfolded root.
  const Mesh bar = box_mesh(Eigen::Vector3d(-1.2, -0.2, -0.2), Eigen::Vector3d(0, 0.2, 0.2));
  const Mesh outer = box_mesh(Eigen::Vector3d(-1.8, -0.9, -0.6), Eigen::Vector3d(0.6, 0.9, 0.6));
  const Eigen::Matrix3d R = Eigen::AngleAxisd(-30 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::MatrixX3d target = bar.V * R.transpose();
  NestedCageOptions o;
  const NestedCageMap map(bar, target, outer, o);
  Rng rng(17);
  int worst_iterations = 0, squeezed = 0;
  double det_min = 1;
  for (int k = 0; k < 20000; ++k) {
    const Eigen::Vector3d y(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                            rng.uniform(-0.3, 0.3));  // around the pivot
    const NestedCageMap::Inverse g = map.inverse(y);
    INFO("y " << y.transpose() << " -> " << g.x.transpose());
    REQUIRE(g.converged);
    Eigen::Matrix3d J;
    CHECK((map.forward(g.x, &J) - y).norm() <= 1e-6 * map.scale());
    REQUIRE(J.determinant() > 0);
    det_min = std::min(det_min, J.determinant());
    squeezed += J.determinant() < 0.2;
    worst_iterations = std::max(worst_iterations, g.iterations);
  }
  INFO("det J down to " << det_min << ", " << squeezed << " samples below 0.2, at most " << worst_iterations
                        << " iterations");
  CHECK(squeezed >=
        3);  // (6: det J down to 0.09; without the pieces' Newton, y = (−0.37, 0.45, 0.01) did not converge)
}

TEST_CASE("nested cages: the edit's binding gives f and its Jacobian for any edited inner cage",
          "[core][coords][nested]") {
  const Setup s;
  const NestedMode mode = GENERATE(NestedMode::Continuous, NestedMode::Discrete);
  INFO((mode == NestedMode::Continuous ? "continuous" : "discrete"));
  NestedCageOptions o;
  o.mode = mode;
  Rng rng(11);
  Eigen::MatrixX3d x(400, 3);
  for (Eigen::Index k = 0; k < x.rows(); ++k) x.row(k) = random_point(rng, k % 3 == 0 ? 1.7 : 0.8).transpose();
  // Bound once at rest (an identity edit), then evaluated for two other edited cages: the map
  // is linear in the edited vertices, so the binding of the rest edit serves them all.
  const NestedCageMap rest(s.inner, s.inner.V, s.outer, o);
  const CageBinding b = rest.bind(x);
  REQUIRE(b.points() == x.rows());
  REQUIRE(b.basis() == s.inner.V.rows());
  Eigen::MatrixX3d other = s.inner.V;
  for (Eigen::Index j = 0; j < other.rows(); ++j) other(j, 1) += 0.05 * std::sin(3 * other(j, 0));
  int inner = 0, shell = 0, outside = 0;
  for (const Eigen::MatrixX3d* target : {&s.target, static_cast<const Eigen::MatrixX3d*>(&other)}) {
    const NestedCageMap map(s.inner, *target, s.outer, o);
    const Eigen::MatrixX3d delta = *target - s.inner.V;
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      const Eigen::Vector3d p = x.row(i).transpose();
      Eigen::Matrix3d J_ref, J;
      const Eigen::Vector3d y_ref = map.forward(p, &J_ref);
      Eigen::Vector3d y;
      b.map(i, p, delta, y, &J);
      const NestedCageMap::Region r = map.region(p);
      const bool moves =
          r == NestedCageMap::Region::Inner || (r == NestedCageMap::Region::Shell && mode == NestedMode::Continuous);
      INFO("point " << i << " region " << static_cast<int>(r));
      REQUIRE(b.inside(i) == (moves ? 1.0f : 0.0f));
      if (!moves) {
        REQUIRE(b.inside(i) == 0.0f);
        ++outside;
        continue;
      }
      (r == NestedCageMap::Region::Inner ? inner : shell)++;
      // (float storage of the coordinates: ~1e-7 of the displacement)
      REQUIRE((y - y_ref).norm() <= 1e-6 * s.outer.V.norm());
      REQUIRE((J - J_ref).norm() <= 1e-4);
    }
  }
  CHECK(inner > 20);
  if (mode == NestedMode::Continuous) CHECK(shell > 50);
  CHECK(outside > 20);
}

TEST_CASE("nested cages: binding an edit with Green coordinates is refused", "[core][coords][nested]") {
  const Setup s;
  NestedCageOptions o;
  o.coords = Coords::Green;
  const NestedCageMap map(s.inner, s.target, s.outer, o);
  REQUIRE_THROWS_AS(map.bind(Eigen::MatrixX3d::Zero(1, 3)), InvalidInput);
}
