#include "seeds.h"

#include <sd/core/coords/binding.h>
#include <sd/core/coords/grid_binding.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/mesh/io.h>
#include <sd/core/polygon/polygon.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/splat/camera.h>
#include <sd/splat/scene_io.h>

#include <Eigen/Geometry>

#include "fixtures.h"

namespace sd::fuzz {

std::map<std::string, std::vector<std::string>> make_seeds() {
  std::map<std::string, std::vector<std::string>> s;
  test::TempDir d;
  Rng rng(5);
  auto file = [&](const std::string& name) { return test::read_bytes(d / name); };

  // Scenes (the scene targets' first byte: 0 refuses invalid records, 1 drops them).
  for (int degree : {0, 1, 3}) {
    const Gaussians g = test::random_gaussians(4, degree, rng);
    for (PlyFormat f : {PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian, PlyFormat::Ascii}) {
      WriteOptions o;
      o.format = f;
      write_gaussians(d / "s.ply", g, o);
      std::string bytes(1, char(degree & 1));
      s["scene_ply"].push_back(bytes.append(file("s.ply")));
    }
    write_gaussians(d / "s.splat", g);
    std::string bytes(1, char(degree & 1));
    s["scene_splat"].push_back(bytes.append(file("s.splat")));
    write_gaussians(d / "s.compressed.ply", g);
    s["scene_ply"].push_back(std::string(1, char(degree & 1)).append(file("s.compressed.ply")));
    for (int version : {2, 3, 4}) {
      WriteOptions o;
      o.spz_version = version;
      write_gaussians(d / "s.spz", g, o);
      s["scene_spz"].push_back(std::string(1, char(degree & 1)).append(file("s.spz")));
    }
  }
  // SOG is not written here: splat-transform's fixture (520 Gaussians, SH degree 3).
  s["scene_sog"].push_back(std::string(1, '\0').append(
      test::read_bytes(std::filesystem::path(SD_SOURCE_DIR) / "tests/data/formats/source.sog")));

  // Meshes: the unit cube and a coarse sphere, in every format written, plus ASCII variants.
  const Mesh cube = mesh_from_lists(
      {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1},
      {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7});
  for (const Mesh* m : {&cube})
    for (const char* ext : {"obj", "off", "ply", "stl"}) {
      write_mesh(d / (std::string("m.") + ext), *m);
      s[std::string("mesh_") + ext].push_back(file(std::string("m.") + ext));
    }
  s["mesh_obj"].push_back(
      "# quads, normals and texture references\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
      "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -2\ng part\nusemtl red\n");
  s["mesh_textured_obj"].push_back(
      "mtllib m.mtl\nusemtl skin\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n"
      "f 1/1/1 2/2/1 3/3/1 4/1/1\nf -4/-3 -3/-2 -2/-1\nf 1//1 2//1 3//1\n");
  s["signal_csv"].push_back("# header, then rows\na,b\n1,2\n3,4.5\n-1e3,0\n");
  s["signal_csv"].push_back("label\n0\n2\n1\n");
  s["signal_json"].push_back("{\"values\": [[1, 2], [3, 4], [5, 6]], \"names\": [\"a\", \"b\"]}");
  s["signal_json"].push_back("{\"labels\": [0, 1, 1]}");
  s["signal_json"].push_back("[0.5, 1.5, 2.5]");
  s["mesh_off"].push_back("OFF\n# comment\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n4 0 2 3 1\n");
  s["mesh_ply"].push_back(
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  s["mesh_stl"].push_back(
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");

  // Polygons.
  Polygon2 square;
  square.V.resize(4, 2);
  square.V << 0, 0, 1, 0, 1, 1, 0, 1;
  write_polygon(d / "p.obj", square);
  write_polygon(d / "p.txt", square);
  s["polygon_obj"] = {file("p.obj"), "v 0 0\nv 2 0\nv 1 1\n", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nl 4 3 2 1 4\n"};
  s["polygon_txt"] = {file("p.txt"), "# x,y\n0,0\n3,0\n3,2\n"};

  // Cameras.
  std::vector<Camera> cams;
  for (int k = 0; k < 2; ++k) {
    Camera c = test::front_camera(64, 48, 60);
    c.name = "view_" + std::to_string(k);
    c.id = k;
    c.set_pose(Eigen::Vector3d(k, 0.5, -3), Eigen::AngleAxisd(0.3 * k, Eigen::Vector3d::UnitY()).toRotationMatrix());
    cams.push_back(c);
  }
  write_cameras_json(d / "cameras.json", cams);
  s["cameras_json"].push_back(file("cameras.json"));
  const std::array<float, 6> box{-1, -1, -1, 1, 1, 1};
  write_nerf_transforms(d / "transforms.json", cams, {"r_0", "r_1"}, &box);
  s["transforms_json"].push_back(file("transforms.json"));
  write_nerf_transforms(d / "transforms.json", cams, {"./a/r_0.png", "b"});
  s["transforms_json"].push_back(file("transforms.json"));

  // Regions.
  s["region_json"] = {"[0, 1, 2]", "{\"vertices\": [7, 3]}", "{\"sphere\": [0, 0, 0, 1.5]}",
                      "{\"box\": [0, 0, 0, 1, 1, 0.5]}"};
  s["region_txt"] = {"0 1 2\n", "3,4\n5\n"};

  // A small radiance-field checkpoint.
  FieldConfig fc;
  fc.grid = {2, 2, 6, 4, 8};
  fc.density_hidden = 8, fc.geometry_features = 4, fc.colour_hidden = 8, fc.colour_layers = 1;
  NerfModel model(fc, {8, 0.95f, 0.01f}, {-1, -1, -1}, {1, 1, 1}, 32, 3);
  for (float& p : model.field().grid().params()) p = static_cast<float>(rng.normal());
  model.occupancy().update(model.field(), model.unit_step(), 1.0, 4);
  model.save(d / "m.ngp");
  s["checkpoint"].push_back(file("m.ngp"));

  // A binding cache: a few points bound to the cube.
  Eigen::MatrixX3d pts(5, 3);
  pts << 0.5, 0.5, 0.5, 0.1, 0.2, 0.3, 0.9, 0.9, 0.1, 2, 2, 2, 0.5, 0.5, 0.01;
  const MvcEvaluator mvc(cube);
  const CageBinding b = CageBinding::bind(mvc, pts);
  BindingWriter w(d / "c.bind", BindingKey{5, static_cast<std::uint64_t>(cube.V.rows()), 1, 2});
  w.append(b);
  w.commit();
  s["binding_cache"].push_back(file("c.bind"));

  // A grid binding cache: points in a ball inside the cube, a coarse grid (built whatever the
  // node count), some cells interpolated and some points exact.
  {
    Eigen::MatrixX3d ball(400, 3);
    for (int i = 0; i < 400; ++i) {
      const Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
      ball.row(i) = (Eigen::Vector3d::Constant(0.5) + (i % 5 == 4 ? 0.45 : 0.25) * d.normalized()).transpose();
    }
    GridBindingOptions go;
    go.cells = 6;
    go.max_node_share = 1e9;
    go.jacobian_tolerance = 1;
    go.position_tolerance = 1;
    const std::size_t nv = static_cast<std::size_t>(cube.V.rows());
    const GridBinding g = GridBinding::bind(
        cube.V, nv, ball,
        [&](const Eigen::Vector3d& x, double* w) {
          MvcEvaluator::Scratch sc;
          return mvc.evaluate(x, w, nullptr, sc, true);
        },
        [&](const Eigen::Ref<const Eigen::MatrixX3d>& p) { return CageBinding::bind(mvc, p); }, {}, go);
    g.save(d / "g.bind", BindingKey{400, nv, 1, 2}, go);
    s["grid_binding_cache"].push_back(file("g.bind"));
  }
  return s;
}

}  // namespace sd::fuzz
