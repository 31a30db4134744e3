// texturetransfer end to end: the generated character through the files (OBJ + MTL out, NCZ PLY,
// report, previews), the naive baseline, artist segments and exclusions, refusals, and the real
// spot.obj as a textured cage over a remeshed, displaced copy with internal parts.
#include <sd/core/image/image.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/texture/character.h>
#include <sd/core/texture/mesh_render.h>
#include <sd/core/texture/ncz_transfer.h>
#include <sd/core/texture/textured_mesh.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
test::ToolRun run(const std::string& args, const fs::path& dir) { return test::run_tool(args, dir); }

Eigen::VectorXd ply_labels(const fs::path& p) {
  VertexAttributes a;
  read_ply_mesh(p, a);
  for (std::size_t k = 0; k < a.names.size(); ++k)
    if (a.names[k] == "label") return a.values.col(static_cast<Eigen::Index>(k));
  FAIL("no label property in " << p);
  return {};
}
}  // namespace

TEST_CASE("texturetransfer on the generated character: textured OBJ, NCZ labels, report, previews",
          "[tools][texture]") {
  test::TempDir d;
  const fs::path ex = d / "ex";
  REQUIRE(run("texturetransfer --make-example " + ex.string() + " --quiet", d.path()).code == 0);
  for (const char* f : {"cage.obj", "cage.mtl", "texture.png", "target.obj", "segments.txt"}) CHECK(fs::exists(ex / f));
  const auto r =
      run("texturetransfer --cage " + (ex / "cage.obj").string() + " --target " + (ex / "target.obj").string() +
              " -o " + (d / "out/head.obj").string() + " --preview " + (d / "prev").string() +
              " --views 2 --size 96 --report " + (d / "r.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  // The same run in the library, from the files the tool read.
  const NczCharacter c = make_ncz_character();
  const TexturedMesh cage = read_textured_obj(ex / "cage.obj");
  const NczResult lib = transfer_texture_ncz(cage, read_mesh(ex / "target.obj"));
  const TexturedMesh out = read_textured_obj(d / "out/head.obj");
  CHECK(fs::equivalent(out.texture, ex / "texture.png"));
  REQUIRE(out.mesh.F.rows() == c.target.F.rows());
  // Faces with a valid corner are textured, their valid corners with the transferred UVs (up to a
  // whole-number shift across the chart's seam); border faces give their NCZ corners the mean of
  // those; faces of NCZ vertices only are not textured (the generated target has no own UVs).
  int textured = 0, border = 0;
  for (Eigen::Index f = 0; f < out.mesh.F.rows(); ++f) {
    int n_valid = 0;
    for (int k = 0; k < 3; ++k) n_valid += lib.valid(c.target.F(f, k));
    REQUIRE(out.face_textured(f) == (n_valid > 0));
    if (n_valid == 0) continue;
    ++(n_valid == 3 ? textured : border);
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) {
      if (!lib.valid(c.target.F(f, k))) continue;
      const Eigen::Vector2d a = out.uv.row(out.fuv(f, k)).transpose(), b = lib.uv.row(c.target.F(f, k)).transpose();
      const Eigen::Vector2d diff = a - b;
      CHECK((diff - diff.array().round().matrix()).norm() < 1e-12);
      mean += a / n_valid;
    }
    for (int k = 0; k < 3; ++k)
      if (!lib.valid(c.target.F(f, k))) CHECK((out.uv.row(out.fuv(f, k)).transpose() - mean).norm() < 1e-12);
  }
  CHECK(textured > 5000);
  CHECK(border > 100);
  // No internal part keeps a texture.
  const Eigen::VectorXd labels = ply_labels(d / "out/head_ncz.ply");
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v) {
    CHECK(labels(v) == static_cast<double>(lib.reason[static_cast<std::size_t>(v)]));
    const CharacterPart p = c.vertex_part[static_cast<std::size_t>(v)];
    if (p != CharacterPart::Head && p != CharacterPart::Accessory) CHECK(labels(v) != 0);
  }
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["vertices"]["valid"] == lib.count(NczReason::Valid));
  REQUIRE(rep["vertex_labels"].size() == static_cast<std::size_t>(c.target.V.rows()));
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v)
    CHECK(rep["vertex_labels"][static_cast<std::size_t>(v)] == labels(v));
  CHECK(rep["vertices"]["segment_culled"] == lib.count(NczReason::SegmentCulled));
  CHECK(rep["faces"]["transferred"] == textured);
  CHECK(rep["faces"]["border"] == border);
  CHECK(rep["faces"]["untextured"] == static_cast<int>(out.mesh.F.rows()) - textured - border);
  CHECK(rep["faces"]["valid_vertices_without_uv"] == 0);
  CHECK(rep["segments"].size() == lib.segments.size());
  CHECK(rep["stages"][2]["removed"] == lib.count(NczReason::SegmentCulled));
  CHECK(rep["seconds"]["transfer"].get<double>() > 0);
  for (const char* f : {"view_0.png", "view_1.png", "cutaway.png"}) {
    int w = 0, h = 0, ch = 0;
    read_image_size(d / "prev" / f, w, h, ch);
    CHECK(w >= 3 * 96);
  }
  // The cutaway shows the internal parts: magenta in the filtered panel, none in the naive one.
  const Image cut = read_image(d / "prev/cutaway.png");
  auto magenta = [&](int x0, int x1) {
    int n = 0;
    for (int y = 0; y < cut.height; ++y)
      for (int x = x0; x < x1; ++x) n += cut.at(x, y, 0) > 0.5f && cut.at(x, y, 1) < 0.15f && cut.at(x, y, 2) > 0.5f;
    return n;
  };
  const int third = cut.width / 3;
  CHECK(magenta(2 * third, cut.width) > 200);
  CHECK(magenta(third, 2 * third) < magenta(2 * third, cut.width) / 10);

  // --naive: every face textured, the internal parts included.
  REQUIRE(run("texturetransfer --cage " + (ex / "cage.obj").string() + " --target " + (ex / "target.obj").string() +
                  " -o " + (d / "naive.obj").string() + " --naive --quiet",
              d.path())
              .code == 0);
  const TexturedMesh nv = read_textured_obj(d / "naive.obj");
  for (Eigen::Index f = 0; f < nv.mesh.F.rows(); ++f) CHECK(nv.face_textured(f));

  // Artist segments (the example's part labels) and an exclusion region over the accessory.
  const auto seg =
      run("texturetransfer --cage " + (ex / "cage.obj").string() + " --target " + (ex / "target.obj").string() +
              " -o " + (d / "seg.obj").string() + " --segments " + (ex / "segments.txt").string() +
              " --exclude sphere:" + std::to_string(c.accessory.x()) + "," + std::to_string(c.accessory.y()) + "," +
              std::to_string(c.accessory.z()) + ",0.3 --report " + (d / "rs.json").string() + " --quiet",
          d.path());
  REQUIRE(seg.code == 0);
  const auto rs = nlohmann::json::parse(test::read_bytes(d / "rs.json"));
  CHECK(rs["segments"].size() == 7);  // the seven part labels; the two eyes share one
  CHECK(rs["vertices"]["excluded"].get<int>() > 50);
  CHECK(rs["cage"]["excluded_faces"].get<int>() > 5);
  const Eigen::VectorXd sl = ply_labels(d / "seg_ncz.ply");
  for (Eigen::Index v = 0; v < c.target.V.rows(); ++v)
    if (c.vertex_part[static_cast<std::size_t>(v)] == CharacterPart::Accessory) CHECK(sl(v) != 0);
}

TEST_CASE("texturetransfer refuses bad input with one line naming the file", "[tools][texture]") {
  test::TempDir d;
  const fs::path ex = d / "ex";
  REQUIRE(run("texturetransfer --make-example " + ex.string() + " --quiet", d.path()).code == 0);
  write_mesh(d / "plain.obj", box_mesh(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1)));
  test::write_text(d / "few.txt", "0 0 0\n");
  test::write_text(d / "word.txt", "0 x 0\n");
  const std::string base =
      "texturetransfer --cage " + (ex / "cage.obj").string() + " --target " + (ex / "target.obj").string();
  struct Case {
    std::string args, expect;
  };
  const std::vector<Case> cases = {
      {"texturetransfer --make-example " + ex.string(), "cage.obj exists"},
      {"texturetransfer --cage " + (d / "plain.obj").string() + " --target " + (ex / "target.obj").string() + " -o " +
           (d / "o.obj").string(),
       "plain.obj: face 0 has no texture coordinates"},
      {base + " -o " + (d / "o.obj").string() + " --segments " + (d / "few.txt").string(),
       "few.txt: 3 labels for the target's"},
      {base + " -o " + (d / "o.obj").string() + " --segments " + (d / "word.txt").string(),
       "word.txt:1: 'x' is not an integer"},
      {base + " -o " + (d / "o.obj").string() + " --exclude faces:1,99999", "'99999' is not a cage face"},
      {base + " -o " + (d / "o.ply").string(), "o.ply: the textured target is written as .obj"},
      {base + " -o " + (ex / "target.obj").string(), "target.obj"},
      {base + " -o " + (d / "o.obj").string() + " --ncz " + (ex / "cage.obj").string(), "cage.obj"},
  };
  for (const Case& c : cases) {
    const auto r = run(c.args + " --quiet", d.path());
    INFO(c.args << "\n" << r.err);
    CHECK(r.code != 0);
    CHECK(r.err.find(c.expect) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(!fs::exists(d / "o.obj"));
  }
}

TEST_CASE("real data: spot.obj's UVs onto a remeshed, displaced spot with internal parts", "[tools][texture][real]") {
  const fs::path spot = test::shared_data() / "meshes/spot.obj";
  if (!fs::exists(spot)) {
    WARN("skipped: " << spot << " not found");
    return;
  }
  test::TempDir d;
  TexturedMesh cage = read_textured_obj(spot);
  REQUIRE(cage.uv.rows() > 0);
  write_image(d / "spot.png", character_texture(256));
  write_textured_obj(d / "spot_cage.obj", cage, d / "spot.png");
  // The target: spot's surface 0.6 % of the diagonal inside, rippled by ±0.3 %, remeshed by
  // marching tetrahedra (no vertex in common with the cage), plus a ball and a box inside.
  const MeshIndex index(cage.mesh);
  Eigen::Vector3d lo = cage.mesh.V.colwise().minCoeff(), hi = cage.mesh.V.colwise().maxCoeff();
  const double diag = (hi - lo).norm();
  const auto field = [&](const Eigen::Vector3d& p) {
    const double dist = index.closest_point(p).distance * (index.inside(p) ? -1 : 1);
    return dist + diag * (0.006 + 0.003 * std::sin(25 * p.x()) * std::cos(25 * p.z()));
  };
  Mesh surface = mesh_implicit(field, lo.array() - 0.02 * diag, hi.array() + 0.02 * diag, diag / 90);
  // Internal parts where spot is thickest (its body).
  Eigen::Vector3d centre = 0.5 * (lo + hi);
  double room = 0;
  for (Eigen::Index v = 0; v < cage.mesh.V.rows(); v += 7)
    for (const double t : {0.3, 0.5}) {
      const Eigen::Vector3d q = (1 - t) * cage.mesh.V.row(v).transpose() + t * 0.5 * (lo + hi);
      const double r = index.inside(q) ? index.closest_point(q).distance : 0;
      if (r > room) room = r, centre = q;
    }
  REQUIRE(room > 0.05 * diag);
  const Mesh ball = test::sphere_mesh(0.4 * room, 0.1 * room, 0.6 * room, centre);
  const Eigen::Vector3d box_centre = centre + Eigen::Vector3d(0.45 * room, 0, 0);
  const Mesh box = box_mesh(box_centre - Eigen::Vector3d::Constant(0.12 * room),
                            box_centre + Eigen::Vector3d::Constant(0.12 * room));
  Mesh target = surface;
  for (const Mesh* part : {&ball, &box}) {
    const Eigen::Index nv = target.V.rows(), nf = target.F.rows();
    target.V.conservativeResize(nv + part->V.rows(), 3);
    target.V.bottomRows(part->V.rows()) = part->V;
    target.F.conservativeResize(nf + part->F.rows(), 3);
    target.F.bottomRows(part->F.rows()) = part->F.array() + static_cast<int>(nv);
  }
  write_mesh(d / "target.obj", target);
  const auto r =
      run("texturetransfer --cage " + (d / "spot_cage.obj").string() + " --target " + (d / "target.obj").string() +
              " -o " + (d / "out.obj").string() + " --report " + (d / "r.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const Eigen::VectorXd labels = ply_labels(d / "out_ncz.ply");
  Eigen::Index outer_valid = 0;
  for (Eigen::Index v = 0; v < target.V.rows(); ++v) {
    if (v < surface.V.rows())
      outer_valid += labels(v) == 0;
    else
      CHECK(labels(v) != 0);  // the ball and the box
  }
  CHECK(outer_valid >= 0.95 * surface.V.rows());  // 97.4 % measured: concave folds see spot itself
  // Where both give a UV on the outer surface, the filter's ray hit and the naive nearest point
  // land on the same texture colour almost everywhere.
  const TexturedMesh c2 = read_textured_obj(d / "spot_cage.obj");
  const NczCage prepared(c2);
  const NczResult res = prepared.transfer(target);
  const Eigen::MatrixX2d naive = prepared.naive(target);
  const Image tex = read_image(d / "spot.png");
  Eigen::Index same = 0, both = 0;
  for (Eigen::Index v = 0; v < surface.V.rows(); ++v) {
    if (!res.valid(v)) continue;
    ++both;
    same +=
        (sample_texture(tex, res.uv(v, 0), res.uv(v, 1)) - sample_texture(tex, naive(v, 0), naive(v, 1))).norm() < 0.1;
  }
  CHECK(same >= 0.9 * both);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["target"]["faces"] == target.F.rows());
}
