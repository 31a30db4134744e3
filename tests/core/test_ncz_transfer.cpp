// Cage-based texture transfer with NCZ filtering ([cage-filtering] §3): exact UVs where the target lies
// on the cage, every internal part NCZ, holes, segment culling, artist exclusions, the naive
// baseline checked by brute force, and the textured OBJ round trip.
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/texture/character.h>
#include <sd/core/texture/mesh_render.h>
#include <sd/core/texture/ncz_transfer.h>
#include <sd/core/texture/textured_mesh.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <map>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// The unit cube as a cage, each side its own UV island in a 3 × 2 atlas.
TexturedMesh atlas_cube() {
  TexturedMesh t;
  t.mesh = box_mesh(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1));
  t.uv.resize(3 * t.mesh.F.rows(), 2);
  t.fuv.resize(t.mesh.F.rows(), 3);
  for (Eigen::Index f = 0; f < t.mesh.F.rows(); ++f) {
    const Eigen::Vector3d n = (t.mesh.V.row(t.mesh.F(f, 1)) - t.mesh.V.row(t.mesh.F(f, 0)))
                                  .cross(t.mesh.V.row(t.mesh.F(f, 2)) - t.mesh.V.row(t.mesh.F(f, 0)))
                                  .transpose();
    int axis = 0;
    n.cwiseAbs().maxCoeff(&axis);
    const int side = 2 * axis + (n(axis) > 0);
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = t.mesh.V.row(t.mesh.F(f, k));
      t.uv.row(3 * f + k) << (side % 3 + 0.05 + 0.45 * (p(a) + 1)) / 3, (side / 3 + 0.05 + 0.45 * (p(b) + 1)) / 2;
      t.fuv(f, k) = static_cast<int>(3 * f + k);
    }
  }
  return t;
}

// 1-to-4 midpoint subdivision (flat: new vertices on the old faces).
Mesh subdivide(const Mesh& m) {
  std::vector<double> xyz(m.V.data(), m.V.data() + 0);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) xyz.insert(xyz.end(), {m.V(i, 0), m.V(i, 1), m.V(i, 2)});
  std::map<std::pair<int, int>, int> mid;
  auto midpoint = [&](int a, int b) {
    auto [it, fresh] = mid.try_emplace({std::min(a, b), std::max(a, b)}, static_cast<int>(xyz.size() / 3));
    if (fresh) {
      const Eigen::Vector3d p = 0.5 * (m.V.row(a) + m.V.row(b));
      xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
    }
    return it->second;
  };
  std::vector<int> tris;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2), ab = midpoint(a, b), bc = midpoint(b, c),
              ca = midpoint(c, a);
    tris.insert(tris.end(), {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca});
  }
  return mesh_from_lists(xyz, tris);
}

Mesh with_part(const Mesh& a, const Mesh& b) {
  Mesh m = a;
  m.V.conservativeResize(a.V.rows() + b.V.rows(), 3);
  m.V.bottomRows(b.V.rows()) = b.V;
  m.F.conservativeResize(a.F.rows() + b.F.rows(), 3);
  m.F.bottomRows(b.F.rows()) = b.F.array() + static_cast<int>(a.V.rows());
  return m;
}

}  // namespace

TEST_CASE("NCZ transfer: exact UVs where the target lies on the cage, an internal part NCZ", "[core][texture]") {
  const TexturedMesh cage = atlas_cube();
  const Mesh surface = subdivide(subdivide(subdivide(cage.mesh)));
  const Mesh inner = test::sphere_mesh(0.5, 0.15, 0.8);
  const Mesh target = with_part(surface, inner);
  const NczResult r = transfer_texture_ncz(cage, target);
  int checked = 0;
  for (Eigen::Index v = 0; v < surface.V.rows(); ++v) {
    REQUIRE(r.valid(v));
    const Eigen::Vector3d p = surface.V.row(v);
    // Inside one side (off the cube's edges), the UV is that side's atlas position, exactly.
    int on = 0, axis = 0;
    for (int k = 0; k < 3; ++k)
      if (std::abs(std::abs(p(k)) - 1) < 1e-12) ++on, axis = k;
    if (on != 1) continue;
    const int side = 2 * axis + (p(axis) > 0), a = (axis + 1) % 3, b = (axis + 2) % 3;
    CHECK(r.uv(v, 0) == Approx((side % 3 + 0.05 + 0.45 * (p(a) + 1)) / 3).margin(1e-12));
    CHECK(r.uv(v, 1) == Approx((side / 3 + 0.05 + 0.45 * (p(b) + 1)) / 2).margin(1e-12));
    ++checked;
  }
  CHECK(checked > 250);
  for (Eigen::Index v = surface.V.rows(); v < target.V.rows(); ++v)
    CHECK(r.reason[static_cast<std::size_t>(v)] != NczReason::Valid);
  CHECK(r.count(NczReason::SelfHit) + r.count(NczReason::SegmentCulled) == static_cast<std::size_t>(inner.V.rows()));
  REQUIRE(r.segments.size() == 2);
  CHECK(r.segments[0].ratio == Approx(1.0));
  CHECK(r.segments[1].culled);
}

TEST_CASE("NCZ transfer: target parts beyond the cage along the ray do not hide a vertex", "[core][texture]") {
  // An inset copy of the cage (0.3 % of the diagonal inward) and, outside the cage beyond its +x
  // side, a second part of the target: a ray from the copy's +x side leaves the cage and would meet
  // that part. Only hits before the cage count, so the whole copy stays valid.
  const TexturedMesh cage = atlas_cube();
  const double inset = 0.003 * std::sqrt(12.0);
  const Mesh shell = [&] {
    Mesh m = subdivide(subdivide(subdivide(cage.mesh)));
    m.V *= 1 - inset;
    return m;
  }();
  const Mesh far_part = test::sphere_mesh(0.6, 0.15, 0.8, Eigen::Vector3d(3, 0, 0));
  const Mesh target = with_part(shell, far_part);
  const NczResult r = transfer_texture_ncz(cage, target);
  std::size_t valid = 0, facing = 0;
  for (Eigen::Index v = 0; v < shell.V.rows(); ++v) {
    valid += r.valid(v);
    facing += shell.V(v, 0) > 0.99 * (1 - inset) && std::abs(shell.V(v, 1)) < 0.5 && std::abs(shell.V(v, 2)) < 0.5;
    if (shell.V(v, 0) > 0.99 * (1 - inset)) CHECK(r.reason[static_cast<std::size_t>(v)] == NczReason::Valid);
  }
  CHECK(facing > 20);  // the vertices whose rays point at the far part
  CHECK(valid == static_cast<std::size_t>(shell.V.rows()));
  // The same part *inside* the cage, between the copy and the +x side, still hides what is behind it.
  const Mesh blocker = test::sphere_mesh(0.06, 0.02, 0.1, Eigen::Vector3d(0.9, 0, 0));
  const NczResult hidden = transfer_texture_ncz(cage, with_part(test::sphere_mesh(0.3, 0.15, 0.8), blocker));
  CHECK(hidden.count(NczReason::SelfHit) > 0);
}

TEST_CASE("NCZ transfer keeps an inset copy of a real closed mesh valid (≥ 99 %)", "[core][texture][data]") {
  const fs::path spot = test::shared_data() / "meshes" / "spot.obj";
  if (!fs::exists(spot)) {
    WARN("SKIPPED: " << spot << " is absent");
    return;
  }
  const TexturedMesh cage = read_textured_obj(spot);
  REQUIRE(cage.fuv.rows() == cage.mesh.F.rows());
  Eigen::Vector3d lo, hi;
  bounding_box(cage.mesh, lo, hi);
  Mesh inset = cage.mesh;
  inset.V -= 0.003 * (hi - lo).norm() * vertex_normals(cage.mesh);
  const NczResult r = transfer_texture_ncz(cage, inset);
  const double share = static_cast<double>(r.count(NczReason::Valid)) / static_cast<double>(inset.V.rows());
  INFO("valid " << r.count(NczReason::Valid) << " of " << inset.V.rows() << ", self hits "
                << r.count(NczReason::SelfHit));
  CHECK(share >= 0.99);
}

TEST_CASE("NCZ transfer on the generated character: internal parts, holes, culling, the accessory, exclusions",
          "[core][texture]") {
  const NczCharacter c = make_ncz_character();
  NczOptions keep;
  keep.cull_segments = false;
  const NczResult before = transfer_texture_ncz(c.cage, c.target, keep);
  const NczResult r = transfer_texture_ncz(c.cage, c.target);
  std::map<CharacterPart, int> valid_before, valid_after, count;
  int head_checked = 0, behind_hole = 0, accessory_outer = 0;
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v) {
    const CharacterPart part = c.vertex_part[static_cast<std::size_t>(v)];
    const NczReason why = r.reason[static_cast<std::size_t>(v)];
    ++count[part];
    valid_before[part] += before.valid(v);
    valid_after[part] += r.valid(v);
    const Eigen::Vector3d p = c.target.V.row(v);
    if (part == CharacterPart::Head) {
      const double mouth = angle_deg(p, c.mouth), hole = angle_deg(p, c.back_hole), acc = angle_deg(p, c.accessory);
      if (hole < c.back_hole_degrees - 4) {
        CHECK(why == NczReason::CageMiss);
        ++behind_hole;
      }
      if (acc < c.accessory_degrees - 3) CHECK(why == NczReason::SelfHit);  // under the accessory
      if (mouth > c.mouth_head_degrees + 4 && hole > c.back_hole_degrees + 4 && acc > 1.5 * c.accessory_degrees + 4) {
        INFO("head vertex " << v << " at " << p.transpose());
        REQUIRE(why == NczReason::Valid);
        // The UV is the cage's latitude–longitude chart at (nearly) the same direction.
        const double u = std::atan2(p.x(), p.z()) / (2 * M_PI), vv = 1 - std::acos(p.y() / p.norm()) / M_PI;
        const double du = std::abs(r.uv(v, 0) - (u < 0 ? u + 1 : u));
        if (vv > 0.05 && vv < 0.95) CHECK(std::min(du, 1 - du) < 0.01);
        CHECK(std::abs(r.uv(v, 1) - vv) < 0.01);
        ++head_checked;
      }
    }
    if (part == CharacterPart::Accessory && std::abs(p.norm() - 0.985) < 1e-9 &&
        angle_deg(p, c.accessory) < c.accessory_degrees - 2) {
      CHECK(why == NczReason::Valid);
      ++accessory_outer;
    }
  }
  CHECK(head_checked > 2500);
  CHECK(behind_hole >= 5);
  CHECK(accessory_outer >= 20);
  // Every internal vertex is NCZ.
  for (const CharacterPart p : {CharacterPart::Skull, CharacterPart::Eye, CharacterPart::Teeth, CharacterPart::Tongue,
                                CharacterPart::MouthBag}) {
    INFO(character_part_name(p));
    CHECK(count[p] > 50);
    CHECK(valid_after[p] == 0);
  }
  // The teeth and the mouth bag had vertices that reached the cage's rim through the mouth:
  // segment culling removed them; the head and the accessory were kept.
  CHECK(valid_before[CharacterPart::Teeth] > 5);
  CHECK(valid_before[CharacterPart::MouthBag] > 5);
  CHECK(r.count(NczReason::SegmentCulled) ==
        static_cast<std::size_t>(valid_before[CharacterPart::Teeth] + valid_before[CharacterPart::MouthBag]));
  for (const NczSegment& s : r.segments) CHECK(s.culled == (s.ratio < 0.5));
  CHECK(valid_after[CharacterPart::Head] == valid_before[CharacterPart::Head]);
  CHECK(valid_after[CharacterPart::Accessory] == valid_before[CharacterPart::Accessory]);

  // Artist segments (a label per face): teeth labelled with the head are no longer culled (the
  // head's ratio carries them), which is why the labels must follow intent.
  NczOptions merged;
  merged.face_segments = c.face_part;
  for (int& l : merged.face_segments)
    if (l == static_cast<int>(CharacterPart::Teeth)) l = static_cast<int>(CharacterPart::Head);
  const NczResult m = transfer_texture_ncz(c.cage, c.target, merged);
  int teeth_valid = 0;
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v)
    teeth_valid += c.vertex_part[static_cast<std::size_t>(v)] == CharacterPart::Teeth && m.valid(v);
  CHECK(teeth_valid == valid_before[CharacterPart::Teeth]);
  CHECK(m.segments.size() == 6);  // head+teeth, skull, eye, tongue, accessory, mouth bag

  // Artist exclusion: the cage faces over the accessory. Its vertices now hit excluded faces, its
  // ratio drops to 0 and it is culled; the head elsewhere is untouched.
  NczOptions ex;
  ex.excluded_cage_faces.assign(static_cast<std::size_t>(c.cage.mesh.F.rows()), 0);
  for (Eigen::Index f = 0; f < c.cage.mesh.F.rows(); ++f) {
    const Eigen::Vector3d centre = (c.cage.mesh.V.row(c.cage.mesh.F(f, 0)) + c.cage.mesh.V.row(c.cage.mesh.F(f, 1)) +
                                    c.cage.mesh.V.row(c.cage.mesh.F(f, 2)))
                                       .transpose();
    ex.excluded_cage_faces[static_cast<std::size_t>(f)] = angle_deg(centre, c.accessory) < 1.6 * c.accessory_degrees;
  }
  const NczResult e = transfer_texture_ncz(c.cage, c.target, ex);
  int acc_valid = 0, acc_excluded = 0;
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v)
    if (c.vertex_part[static_cast<std::size_t>(v)] == CharacterPart::Accessory)
      acc_valid += e.valid(v), acc_excluded += e.reason[static_cast<std::size_t>(v)] == NczReason::Excluded;
  CHECK(acc_valid == 0);
  CHECK(acc_excluded >= 0.9 * valid_before[CharacterPart::Accessory]);
}

TEST_CASE("the naive baseline gives every vertex, internal parts included, the nearest cage point's UV",
          "[core][texture]") {
  const NczCharacter c = make_ncz_character();
  const Eigen::MatrixX2d naive = transfer_texture_naive(c.cage, c.target);
  const NczResult r = transfer_texture_ncz(c.cage, c.target);
  const Mesh& cm = c.cage.mesh;
  int internal = 0;
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v) {
    const CharacterPart part = c.vertex_part[static_cast<std::size_t>(v)];
    const bool inside = part != CharacterPart::Head && part != CharacterPart::Accessory;
    internal += inside;
    if (inside) CHECK_FALSE(r.valid(v));
    // Every vertex is checked: those near the cage go through the nearest-face grid, the deep
    // ones through the BVH.
    // Brute force: the nearest points over every cage triangle (ties kept: a point midway between
    // two cage columns has two), and their interpolated UVs; the naive UV is one of them.
    const Eigen::Vector3d p = c.target.V.row(v);
    std::vector<std::pair<double, Eigen::Vector2d>> candidates;
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index f = 0; f < cm.F.rows(); ++f) {
      const Eigen::Vector3d a = cm.V.row(cm.F(f, 0)), b = cm.V.row(cm.F(f, 1)), cc = cm.V.row(cm.F(f, 2));
      const Eigen::Vector3d q = closest_point_on_triangle(p, a, b, cc);
      const double d = (q - p).norm();
      best = std::min(best, d);
      const double A = (b - a).cross(cc - a).norm();
      const double la = (b - q).cross(cc - q).norm() / A, lb = (cc - q).cross(a - q).norm() / A, lc = 1 - la - lb;
      candidates.emplace_back(d, la * c.cage.uv.row(c.cage.fuv(f, 0)).transpose() +
                                     lb * c.cage.uv.row(c.cage.fuv(f, 1)).transpose() +
                                     lc * c.cage.uv.row(c.cage.fuv(f, 2)).transpose());
    }
    bool found = false;
    for (const auto& [d, uv] : candidates)
      found = found || (d <= best + 1e-9 && (naive.row(v).transpose() - uv).norm() < 1e-6);
    INFO("vertex " << v << " " << character_part_name(part) << " at " << p.transpose() << " naive uv " << naive.row(v));
    CHECK(found);
  }
  CHECK(internal > 200);
}

TEST_CASE("textured OBJ round trip, the target's own UVs kept at NCZ corners, and the preview renderer",
          "[core][texture]") {
  test::TempDir d;
  const TexturedMesh cube = atlas_cube();
  write_image(d / "tex.png", character_texture(64));
  write_textured_obj(d / "cube.obj", cube, d / "tex.png");
  const TexturedMesh back = read_textured_obj(d / "cube.obj");
  CHECK(back.mesh.V == cube.mesh.V);
  CHECK(back.mesh.F == cube.mesh.F);
  CHECK(back.fuv == cube.fuv);
  CHECK((back.uv - cube.uv).cwiseAbs().maxCoeff() < 1e-15);
  CHECK(fs::equivalent(back.texture, d / "tex.png"));
  CHECK(back.material == "textured");
  // Quads with v/vt/vn corners, negative indices and a corner without UV.
  test::write_text(d / "q.obj",
                   "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
                   "f 1/1/1 2/2/1 3/3/1 4/4/1\nf -4 -2 -1\nf 1/-4 2//1 3/3\n");
  const TexturedMesh q = read_textured_obj(d / "q.obj");
  REQUIRE(q.mesh.F.rows() == 4);
  CHECK(q.fuv.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(q.fuv.row(2) == Eigen::RowVector3i(-1, -1, -1));
  CHECK(q.fuv.row(3) == Eigen::RowVector3i(0, -1, 2));
  CHECK(q.texture.empty());
  test::write_text(d / "bad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/2 3/1\n");
  CHECK_THROWS_WITH(read_textured_obj(d / "bad.obj"),
                    Catch::Contains("bad.obj:5") && Catch::Contains("texture coordinate 2 of 1"));

  // textured_target: valid corners take the transferred UV, NCZ corners their own.
  Mesh tri = mesh_from_lists({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}, {0, 1, 2, 1, 3, 2});
  TexturedMesh own;
  own.mesh = tri;
  own.uv = (Eigen::MatrixX2d(4, 2) << 0.1, 0.1, 0.2, 0.2, 0.3, 0.3, 0.4, 0.4).finished();
  own.fuv = (Eigen::MatrixX3i(2, 3) << 0, 1, 2, -1, 3, 2).finished();
  Eigen::MatrixX2d uv = Eigen::MatrixX2d::Constant(4, 2, 0.9);
  uv.row(3) << 0.5, 0.7;
  TexturedTargetStats st;
  const TexturedMesh out = textured_target(tri, uv, {1, 0, 1, 1}, &own, &st);
  REQUIRE(out.face_textured(0));
  CHECK(out.uv.row(out.fuv(0, 0)) == Eigen::RowVector2d(0.9, 0.9));
  CHECK(out.uv.row(out.fuv(0, 1)) == Eigen::RowVector2d(0.2, 0.2));  // NCZ vertex 1 keeps its own
  // Face 1's NCZ corner has no own UV: it takes the mean of the face's valid corners (3 and 2).
  REQUIRE(out.face_textured(1));
  CHECK((out.uv.row(out.fuv(1, 0)) - Eigen::RowVector2d(0.7, 0.8)).norm() < 1e-15);
  CHECK(out.uv.row(out.fuv(1, 1)) == Eigen::RowVector2d(0.5, 0.7));
  CHECK(st.border == 2);
  CHECK(st.untextured == 0);
  CHECK(st.valid_without_uv == 0);
  // Without own UVs: a valid vertex whose every face touches an NCZ vertex still has its UV.
  const TexturedMesh bare = textured_target(tri, uv, {0, 0, 0, 1}, nullptr, &st);
  CHECK(bare.face_textured(1));
  CHECK_FALSE(bare.face_textured(0));  // no valid corner, no own UVs
  CHECK(bare.uv.row(bare.fuv(1, 1)) == Eigen::RowVector2d(0.5, 0.7));
  CHECK(st.border == 1);
  CHECK(st.untextured == 1);
  CHECK(st.valid_without_uv == 0);

  // The preview: a textured cube seen from the front fills the middle with texture colours; the
  // same mesh with per-vertex colours shows those.
  const Image tex = character_texture(64);
  MeshShading sh;
  sh.texture = &tex;
  const auto views = orbit_mesh_views(cube.mesh, 2, 64, 64);
  const Image img = render_mesh(cube, views[0], sh);
  CHECK(img.at(32, 32, 0) + img.at(32, 32, 1) + img.at(32, 32, 2) > 0.3);
  CHECK(img.at(0, 0, 0) == Approx(sh.background[0]));
  MeshShading flat;
  flat.vertex_colours = Eigen::MatrixX3d::Zero(cube.mesh.V.rows(), 3);
  flat.vertex_colours.col(0).setOnes();
  TexturedMesh plain;
  plain.mesh = cube.mesh;
  const Image red = render_mesh(plain, views[0], flat);
  CHECK(red.at(32, 32, 0) > 0.25);
  CHECK(red.at(32, 32, 1) == 0.0f);
}

TEST_CASE("NCZ transfer refuses what it cannot use", "[core][texture]") {
  TexturedMesh bare;
  bare.mesh = box_mesh(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1));
  const Mesh target = test::sphere_mesh(0.5, 0.2, 0.8);
  CHECK_THROWS_WITH(transfer_texture_ncz(bare, target), Catch::Contains("no texture coordinates"));
  const TexturedMesh cube = atlas_cube();
  NczOptions o;
  o.face_segments = {1, 2};
  CHECK_THROWS_WITH(transfer_texture_ncz(cube, target, o), Catch::Contains("segment labels"));
  o = {};
  o.excluded_cage_faces = {1};
  CHECK_THROWS_WITH(transfer_texture_ncz(cube, target, o), Catch::Contains("exclusion flags"));
  o = {};
  o.threshold = 1.5;
  CHECK_THROWS_AS(transfer_texture_ncz(cube, target, o), InvalidInput);
  CHECK_THROWS_AS(transfer_texture_ncz(cube, Mesh{}), InvalidInput);
}
