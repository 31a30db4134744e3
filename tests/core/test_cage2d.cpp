// 2D cages: polygon input, mask outlines, Theorem 1's broken lines, CSIR and the guarantees.
#include <sd/core/error.h>
#include <sd/core/image/image.h>
#include <sd/core/polygon/cage2d.h>
#include <sd/core/polygon/polygon.h>

#include <catch2/catch.hpp>
#include <cmath>

#include "fixtures.h"

using namespace sd;

namespace {
Polygon2 make(const std::vector<Eigen::Vector2d>& v) {
  Polygon2 p;
  p.V.resize(static_cast<Eigen::Index>(v.size()), 2);
  for (std::size_t i = 0; i < v.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  if (signed_area(p) < 0) p.V = p.V.colwise().reverse().eval();
  return p;
}
// A band of width 0.5 along the spiral r = 1 + θ/2π: turns 0.5 apart, so coarse cages overlap.
Polygon2 spiral(double turns, int per_turn) {
  std::vector<Eigen::Vector2d> out, in;
  const int n = static_cast<int>(turns * per_turn);
  for (int i = 0; i <= n; ++i) {
    const double t = 2 * M_PI * i / per_turn, r = 1 + t / (2 * M_PI);
    out.emplace_back((r + 0.25) * std::cos(t), (r + 0.25) * std::sin(t));
    in.emplace_back((r - 0.25) * std::cos(t), (r - 0.25) * std::sin(t));
  }
  out.insert(out.end(), in.rbegin(), in.rend());
  return make(out);
}
// A comb: a base bar and `teeth` teeth of width 1 − gap and height h.
Polygon2 comb(int teeth, double gap, double h) {
  std::vector<Eigen::Vector2d> v{{0, 0}, {teeth * 1.0, 0}};
  for (int k = teeth - 1; k >= 0; --k) {
    const double x0 = k, x1 = k + 1 - gap;
    if (k < teeth - 1)
      v.emplace_back(x1, 1);
    else
      v.emplace_back(x1 + gap, 1 + h);
    v.emplace_back(x1, 1 + h);
    v.emplace_back(x0, 1 + h);
    if (k > 0) v.emplace_back(x0, 1);
  }
  return make(v);
}
bool inside_convex(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d a = poly[i], b = poly[(i + 1) % poly.size()];
    if ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x() <= 0) return false;
  }
  return true;
}
}  // namespace

TEST_CASE("polygons read from OBJ v/l and x y lists, made counter-clockwise", "[cage2d][io]") {
  test::TempDir d;
  test::write_text(d / "p.obj",
                   "# Blender\no Plane\nv 0 0 0\nv 0 1 0\nv 1 1 0\nv 1 0 0\nvn 0 0 1\ns off\nl 1 2 3 4 1\n");
  const Polygon2 p = read_polygon(d / "p.obj");
  REQUIRE(p.size() == 4);
  CHECK(signed_area(p) == Approx(1.0));  // the file is clockwise; reading reverses it
  test::write_text(d / "p.txt", "# x y\n0 0\n2, 0\n2 1\n\n0 1\n0 0\n");
  const Polygon2 q = read_polygon(d / "p.txt");
  CHECK(q.size() == 4);  // the repeated closing vertex is dropped
  CHECK(signed_area(q) == Approx(2.0));
  write_polygon(d / "out.obj", q);
  write_polygon(d / "out.txt", q);
  CHECK(read_polygon(d / "out.obj").V == q.V);
  CHECK(read_polygon(d / "out.txt").V == q.V);
  test::write_text(d / "two.txt", "0 0\n1 1\n");
  CHECK_THROWS_WITH(read_polygon(d / "two.txt"), Catch::Contains("at least 3 vertices"));
  test::write_text(d / "bad.txt", "0 0\n1 x\n2 2\n");
  CHECK_THROWS_WITH(read_polygon(d / "bad.txt"), Catch::Contains("bad.txt:2: expected 'x y'"));
  // Collinear points, and a vertex so far out that the area's terms cancel: no orientation.
  test::write_text(d / "line.txt", "0 0\n1 1\n2 2\n");
  CHECK_THROWS_WITH(read_polygon(d / "line.txt"), Catch::Contains("line.txt: the polygon has zero area"));
  // (The input the polygon_obj fuzzer found: its area's sign flipped when the loop was reversed.)
  std::filesystem::copy_file(
      std::filesystem::path(SD_SOURCE_DIR) / "tests/fuzz/regressions/polygon_obj/huge-coordinate-orientation",
      d / "far.obj");
  CHECK_THROWS_WITH(read_polygon(d / "far.obj"), Catch::Contains("too far apart in magnitude"));
  test::write_text(d / "mesh.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  CHECK_THROWS_WITH(read_polygon(d / "mesh.obj"), Catch::Contains("this is a mesh"));
  test::write_text(d / "idx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 7\n");
  CHECK_THROWS_WITH(read_polygon(d / "idx.obj"), Catch::Contains("out of range"));
  CHECK_FALSE(is_simple_polygon(make({{0, 0}, {1, 1}, {1, 0}, {0, 1}})));  // a bow tie
  CHECK(is_simple_polygon(spiral(2.5, 40)));
}

TEST_CASE("mask outlines by marching squares, either polarity", "[cage2d][io]") {
  test::TempDir d;
  for (bool dark : {false, true}) {
    Image img(120, 100, 1, dark ? 1.0f : 0.0f);
    for (int y = 0; y < 100; ++y)
      for (int x = 0; x < 120; ++x)
        if (std::hypot(x - 60.0, y - 50.0) < 30 || (x >= 10 && x < 20 && y >= 10 && y < 20))  // disc + small square
          img.at(x, y, 0) = dark ? 0.0f : 1.0f;
    write_image(d / "m.png", img);
    const MaskOutline mo = polygon_from_mask(d / "m.png");
    const Polygon2& p = mo.outline;
    const MaskOutlineStats& info = mo.stats;
    CHECK(info.inverted == dark);
    CHECK(info.loops == 2);
    // The largest region is the disc: area close to π·30² (pixel-centre outline: a bit smaller).
    CHECK(signed_area(p) == Approx(M_PI * 900).epsilon(0.04));
    CHECK(is_simple_polygon(p));
    const Eigen::Vector2d c = p.V.colwise().mean();
    CHECK(c.x() == Approx(59.5).margin(0.6));
    CHECK(c.y() == Approx(99 - 49.5).margin(0.6));  // y up
  }
  Image empty(20, 20, 1, 0.0f);
  write_image(d / "e.png", empty);
  CHECK_THROWS_WITH(polygon_from_mask(d / "e.png"), Catch::Contains("no foreground"));
}

TEST_CASE("Theorem 1: two broken lines from p_u to p_d inside Ω", "[cage2d][csir]") {
  SECTION("a hexagonal lens with vertices on both sides") {
    // p_u = (0, 2) on top, p_d = (0, −2) below; V_l on the left (counter-clockwise from p_u).
    const std::vector<Eigen::Vector2d> omega{{0, 2}, {-1, 1}, {-1.2, -0.5}, {0, -2}, {1, -1}, {1.1, 0.8}};
    std::vector<std::vector<Eigen::Vector2d>> lines;
    REQUIRE(detail::csir_broken_lines(omega, 3, {1.0 / 3.0, 2.0 / 3.0}, lines));
    REQUIRE(lines.size() == 2);
    REQUIRE(!lines[0].empty());
    REQUIRE(lines[0].size() == lines[1].size());
    for (std::size_t k = 0; k < lines[0].size(); ++k) {
      CHECK(inside_convex(omega, lines[0][k]));
      CHECK(inside_convex(omega, lines[1][k]));
      CHECK(lines[0][k].x() < lines[1][k].x());  // t = 1/3 stays nearer V_l (the left)
    }
    // Each u_i lies on a segment l_i r_i between a left and a right boundary vertex, at t.
    bool found = false;
    for (std::size_t l = 1; l < 3; ++l)
      for (std::size_t r = 4; r < 6; ++r)
        found |= (lines[0][0] - (omega[l] * (2.0 / 3.0) + omega[r] / 3.0)).norm() < 1e-12;
    CHECK(found);
  }
  SECTION("an edge p_u p_d on the boundary: that line is the edge itself") {
    const std::vector<Eigen::Vector2d> omega{{0, 2}, {0, -2}, {1, -1}, {1.2, 1}};
    std::vector<std::vector<Eigen::Vector2d>> lines;
    REQUIRE(detail::csir_broken_lines(omega, 1, {1.0 / 3.0, 2.0 / 3.0}, lines));
    CHECK(lines[0].empty());
    REQUIRE(lines[1].size() == 1);
    CHECK(inside_convex(omega, lines[1][0]));
  }
  SECTION("a non-convex Ω: the constrained triangulation keeps every segment inside") {
    // An L-shaped region; its unconstrained Delaunay triangles would leave it.
    const std::vector<Eigen::Vector2d> omega{{0, 3}, {-1, 3}, {-1, -1}, {2, -1}, {2, 0}, {0, 0}};
    std::vector<std::vector<Eigen::Vector2d>> lines;
    REQUIRE(detail::csir_broken_lines(omega, 3, {1.0 / 3.0, 2.0 / 3.0}, lines));
    const Polygon2 region = make(omega);
    for (const auto& line : lines) {
      std::vector<Eigen::Vector2d> path{omega[0]};
      path.insert(path.end(), line.begin(), line.end());
      path.push_back(omega[3]);
      for (std::size_t k = 0; k + 1 < path.size(); ++k) {
        // No segment of R crosses ∂Ω: each midpoint is inside (winding number via the cage check).
        const Eigen::Vector2d mid = 0.5 * (path[k] + path[k + 1]);
        Polygon2 dot = make(
            {mid + Eigen::Vector2d(-1e-6, -1e-6), mid + Eigen::Vector2d(1e-6, -1e-6), mid + Eigen::Vector2d(0, 1e-6)});
        CHECK(verify_polygon_cage(region, dot).model_vertices_outside == 0);
      }
    }
  }
}

TEST_CASE("a spiral's coarse cage overlaps itself and CSIR removes every overlap", "[cage2d][csir]") {
  const Polygon2 m = spiral(2.5, 60);
  Cage2dOptions o;
  o.target_vertices = 12;
  const Polygon2 coarse = simplify_polygon_envelope(m, o).cage;
  CHECK(polygon_self_crossings(coarse) > 0);  // the paper's situation (Fig. 8a)
  CHECK_FALSE(verify_polygon_cage(coarse, m).touches_model);
  const PolygonCage cage_built = build_polygon_cage(m, o);
  const Polygon2& cage = cage_built.cage;
  const Cage2dStats& st = cage_built.stats;
  const PolygonCageCheck v = verify_polygon_cage(cage, m);
  INFO(v.verdict() << " fallback: " << st.fallback_reason);
  CHECK(v.ok());
  CHECK_FALSE(st.fell_back);
  CHECK(st.csir_lenses >= 1);
  CHECK(st.coarse_crossings == polygon_self_crossings(coarse));
  CHECK(st.csir_added_vertices == static_cast<long>(cage.size()) - coarse.size());
  // The band's turns leave no room for 12 vertices: the method stops and says so.
  CHECK(st.stop_reason == "no valid collapse left");
  // Refusing overlaps at collapse time instead also gives a valid cage, without CSIR.
  o.csir = false;
  const PolygonCage strict_built = build_polygon_cage(m, o);
  const Polygon2& strict = strict_built.cage;
  const Cage2dStats& st2 = strict_built.stats;
  CHECK(verify_polygon_cage(strict, m).ok());
  CHECK(st2.rejected_self > 0);
  CHECK(st2.csir_lenses == 0);
}

TEST_CASE("polygon cages reach the requested count and hold every guarantee", "[cage2d]") {
  std::vector<Eigen::Vector2d> star;
  for (int i = 0; i < 40; ++i) {
    const double t = 2 * M_PI * i / 40, r = i % 2 ? 0.45 : 1.0;
    star.emplace_back(r * std::cos(t), r * std::sin(t));
  }
  const Polygon2 shapes[] = {comb(8, 0.4, 4), make(star), spiral(1.5, 50)};
  const int counts[] = {10, 12, 24};
  for (int s = 0; s < 3; ++s) {
    Cage2dOptions o;
    o.target_vertices = counts[s];
    const PolygonCage cage_built = build_polygon_cage(shapes[s], o);
    const Polygon2& cage = cage_built.cage;
    const Cage2dStats& st = cage_built.stats;
    const PolygonCageCheck v = verify_polygon_cage(cage, shapes[s]);
    INFO("shape " << s << ": " << v.verdict() << ", " << cage.size() << " vertices, " << st.stop_reason);
    CHECK(v.ok());
    CHECK(st.stop_reason == "target reached");
    CHECK(cage.size() == counts[s] + st.csir_added_vertices);
    CHECK(signed_area(cage) > signed_area(shapes[s]));
  }
}

TEST_CASE("polygon distances: two concentric squares", "[cage2d]") {
  const Polygon2 inner = make({{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}), outer = make({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  const PolygonDistances d = polygon_distances(inner, outer, 4000);
  CHECK(d.max_ab == Approx(1.0));
  CHECK(d.mean_ab == Approx(1.0));
  CHECK(d.max_ba == Approx(std::sqrt(2.0)));  // outer corners to inner corners
  CHECK(d.mean_ba > 1.0);
  CHECK(d.mean_ba < std::sqrt(2.0));
  CHECK(d.hausdorff() == Approx(std::sqrt(2.0)));
  CHECK(d.diagonal == Approx(std::sqrt(8.0)));
}

TEST_CASE("polygon cage verification catches each broken guarantee", "[cage2d]") {
  const Polygon2 square = make({{0, 0}, {1, 0}, {1, 1}, {0, 1}});
  const Polygon2 big = make({{-1, -1}, {2, -1}, {2, 2}, {-1, 2}});
  CHECK(verify_polygon_cage(big, square).ok());
  CHECK(verify_polygon_cage(square, square).touches_model);
  CHECK(verify_polygon_cage(make({{0.2, 0.2}, {0.8, 0.2}, {0.8, 0.8}, {0.2, 0.8}}), square).model_vertices_outside ==
        4);
  CHECK_FALSE(verify_polygon_cage(make({{-1, -1}, {2, 2}, {2, -1}, {-1, 2}}), square).simple);
  CHECK(verify_polygon_cage(make({{-1, -1}, {0.5, 0.5}, {2, -1}, {2, 2}, {-1, 2}}), square).touches_model);
  Cage2dOptions o;
  o.target_vertices = 10;
  CHECK_THROWS_WITH(build_polygon_cage(square, o), Catch::Contains("model has only 4"));
  CHECK_THROWS_WITH(build_polygon_cage(make({{0, 0}, {1, 1}, {1, 0}, {0, 1}}), o), Catch::Contains("crosses itself"));
}
