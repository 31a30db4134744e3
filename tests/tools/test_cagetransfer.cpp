// cagetransfer end to end: signals in every file form, linear precision through the files, labels
// cage → mesh → cage, split components labelled like the unbroken mesh, scenes coloured, the real
// wild truck through cagebuild's proxy, and one-line refusals.
#include <sd/core/coords/signal.h>
#include <sd/core/coords/transfer.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/splat/scene_io.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
test::ToolRun run(const std::string& args, const fs::path& dir) { return test::run_tool(args, dir); }

std::string csv_of(const Eigen::MatrixXd& v, const std::string& header) {
  std::ostringstream o;
  o.precision(17);
  if (!header.empty()) o << header << "\n";
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    for (Eigen::Index k = 0; k < v.cols(); ++k) o << (k ? "," : "") << v(i, k);
    o << "\n";
  }
  return o.str();
}

// The column `name` of a PLY mesh's vertex properties.
Eigen::VectorXd ply_column(const fs::path& p, const std::string& name) {
  VertexAttributes a;
  read_ply_mesh(p, a);
  for (std::size_t k = 0; k < a.names.size(); ++k)
    if (a.names[k] == name) return a.values.col(static_cast<Eigen::Index>(k));
  FAIL("no property " << name << " in " << p);
  return {};
}

// A closed target inside the unit-sphere cage: a finer sphere of radius 0.85.
Mesh inner_sphere() {
  Mesh m = test::sphere_mesh(0.85, 0.12, 1.0);
  return m;
}
}  // namespace

TEST_CASE("cagetransfer carries a linear signal from a CSV exactly; JSON and PLY signals read alike",
          "[tools][transfer]") {
  test::TempDir d;
  const Mesh cage = test::sphere_cage(0.35);
  write_mesh(d / "cage.obj", cage);
  Mesh target = inner_sphere();
  // One vertex outside the cage: MVC extrapolates linear functions there too.
  target.V.row(0) = Eigen::RowVector3d(1.6, 0.1, -0.2);
  write_mesh(d / "target.obj", target);
  Eigen::MatrixXd S(cage.V.rows(), 2);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i)
    S(i, 0) = 2 * cage.V(i, 0) - cage.V(i, 1) + 0.5 * cage.V(i, 2) + 3, S(i, 1) = -4;
  test::write_text(d / "s.csv", "# two channels\n" + csv_of(S, "lin,const"));
  const auto r = run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / "s.csv").string() +
                         " --target " + (d / "target.obj").string() + " -o " + (d / "out.ply").string() + " --values " +
                         (d / "v.csv").string() + " --report " + (d / "r.json").string() + " --quiet",
                     d.path());
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  const Signal v = read_signal(d / "v.csv", target.V.rows(), "vertices", false);
  REQUIRE(v.names == std::vector<std::string>{"lin", "const"});
  for (Eigen::Index i = 0; i < target.V.rows(); ++i) {
    const Eigen::RowVector3d p = target.V.row(i);
    CHECK(v.values(i, 0) == Approx(2 * p.x() - p.y() + 0.5 * p.z() + 3).margin(1e-9));
    CHECK(v.values(i, 1) == Approx(-4).margin(1e-9));
  }
  // The PLY holds the mesh, colours and the signal (float) as properties.
  VertexAttributes a;
  const Mesh back = read_ply_mesh(d / "out.ply", a);
  CHECK(back.F == target.F);
  CHECK(back.V == target.V);
  CHECK(a.names == std::vector<std::string>{"red", "green", "blue", "lin", "const"});
  CHECK((a.values.col(3) - v.values.col(0)).cwiseAbs().maxCoeff() < 1e-5);
  // Colours follow the scalar: the highest value is the brightest end of the ramp.
  Eigen::Index top = 0, bottom = 0;
  v.values.col(0).maxCoeff(&top);
  v.values.col(0).minCoeff(&bottom);
  CHECK(a.values.row(top).head(3).sum() > a.values.row(bottom).head(3).sum() + 200);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["target"]["outside_cage"] == 1);
  CHECK(rep["signal"]["columns"] == 2);
  CHECK(rep["direction"] == "cage to target");

  // The same signal as JSON rows, and as the cage's own PLY properties.
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < S.rows(); ++i) rows.push_back({S(i, 0), S(i, 1)});
  test::write_text(d / "s.json", nlohmann::json{{"values", rows}, {"names", {"lin", "const"}}}.dump());
  VertexAttributes ca;
  ca.names = {"lin", "const"};
  ca.values = S;
  write_ply_mesh(d / "cage_signal.ply", cage, Eigen::MatrixX3d(), ca);
  for (const char* f : {"s.json", "cage_signal.ply"}) {
    const auto r2 =
        run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / f).string() + " --target " +
                (d / "target.obj").string() + " -o " + (d / "out2.csv").string() + " --quiet",
            d.path());
    REQUIRE(r2.code == 0);
    const Signal v2 = read_signal(d / "out2.csv", target.V.rows(), "vertices", false);
    // PLY stores float: the signal is rounded to float before the transfer.
    CHECK((v2.values - v.values).cwiseAbs().maxCoeff() < (std::string(f) == "s.json" ? 1e-12 : 1e-5));
  }
}

TEST_CASE("cagetransfer labels: cage -> mesh -> cage round trip, and the components of a broken mesh",
          "[tools][transfer]") {
  test::TempDir d;
  const Mesh cage = test::sphere_cage(0.3);
  write_mesh(d / "cage.obj", cage);
  // Three bands of a harmonic height on the cage: a clean segmentation.
  const Mesh target = inner_sphere();
  write_mesh(d / "target.obj", target);
  const auto r = run("cagetransfer --cage " + (d / "cage.obj").string() + " --harmonic y --bands 3 --target " +
                         (d / "target.obj").string() + " -o " + (d / "labels.ply").string() + " --cage-out " +
                         (d / "cage_labels.ply").string() + " --report " + (d / "r.json").string() + " --quiet",
                     d.path());
  REQUIRE(r.code == 0);
  const Eigen::VectorXd cage_labels = ply_column(d / "cage_labels.ply", "label");
  const Eigen::VectorXd mesh_labels = ply_column(d / "labels.ply", "label");
  // The cage's labels are the bands of the harmonic height, computed here independently of the tool.
  const std::vector<int> bands = field_bands(harmonic_height(cage, Eigen::Vector3d::UnitY()), 3);
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) CHECK(cage_labels(i) == bands[static_cast<std::size_t>(i)]);
  // Every band reaches the mesh, ordered by height: band 0 below band 2.
  std::array<double, 3> mean_y{}, count{};
  for (Eigen::Index i = 0; i < target.V.rows(); ++i) {
    const int l = static_cast<int>(mesh_labels(i));
    REQUIRE((l >= 0 && l < 3));
    mean_y[l] += target.V(i, 1), count[l] += 1;
  }
  for (int l = 0; l < 3; ++l) REQUIRE(count[l] > 20);
  CHECK(mean_y[0] / count[0] < mean_y[1] / count[1]);
  CHECK(mean_y[1] / count[1] < mean_y[2] / count[2]);
  auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["components"]["components"] == 1);
  CHECK(rep["result"]["classes"] == 3);

  // Back onto the cage from the mesh's labels (the PLY's 'label' property).
  const auto back =
      run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / "labels.ply").string() +
              " --target " + (d / "target.obj").string() + " --reverse -o " + (d / "pooled.json").string() + " --quiet",
          d.path());
  REQUIRE(back.code == 0);
  const Signal pooled = read_signal(d / "pooled.json", cage.V.rows(), "cage vertices", false);
  REQUIRE(pooled.labels);
  // Most labels come back; those that do not sit on a band boundary (a neighbour on the cage holds
  // another label), where the target's vertices between two bands are shared out by the pooling.
  // (within two edges of a vertex with another label).
  std::vector<char> boundary(static_cast<std::size_t>(cage.V.rows()), 0);
  const auto edges = mesh_edges(cage);
  for (const auto& [a, b] : edges)
    if (cage_labels(a) != cage_labels(b))
      boundary[static_cast<std::size_t>(a)] = boundary[static_cast<std::size_t>(b)] = 1;
  std::vector<char> near_boundary = boundary;
  for (const auto& [a, b] : edges)
    if (boundary[static_cast<std::size_t>(a)] || boundary[static_cast<std::size_t>(b)])
      near_boundary[static_cast<std::size_t>(a)] = near_boundary[static_cast<std::size_t>(b)] = 1;
  boundary = near_boundary;
  Eigen::Index same = 0, off_boundary = 0;
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) {
    same += pooled.values(i, 0) == cage_labels(i);
    off_boundary += pooled.values(i, 0) != cage_labels(i) && !boundary[static_cast<std::size_t>(i)];
  }
  INFO("labels back: " << same << " of " << cage.V.rows() << ", off the boundary band: " << off_boundary);
  CHECK(same >= 0.95 * cage.V.rows());
  CHECK(off_boundary <= cage.V.rows() / 50);  // measured 587 back, 6 off the band

  // The same surface broken as a wild mesh is: cut into 27 pieces by a grid (the vertices on the
  // cuts duplicated), each piece jittered by 1e-3. The labels follow the cage, not the pieces: they
  // equal the unbroken mesh's labels, and pieces inside one band take that band whole.
  Mesh broken;
  std::vector<double> xyz;
  std::vector<int> tris;
  std::map<std::pair<int, int>, int> copy;  // (piece, vertex) → new vertex
  std::vector<int> source;                  // new vertex → old vertex
  Rng rng(9);
  std::map<int, Eigen::RowVector3d> shift;
  for (Eigen::Index f = 0; f < target.F.rows(); ++f) {
    const Eigen::RowVector3d c =
        (target.V.row(target.F(f, 0)) + target.V.row(target.F(f, 1)) + target.V.row(target.F(f, 2))) / 3;
    int piece = 0;
    for (int k = 0; k < 3; ++k)
      piece = 3 * piece + std::clamp(static_cast<int>(std::floor((c(k) + 0.85) / (1.7 / 3))), 0, 2);
    if (!shift.count(piece))
      shift[piece] = Eigen::RowVector3d(rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3));
    for (int k = 0; k < 3; ++k) {
      const int v = target.F(f, k);
      auto [it, fresh] = copy.try_emplace({piece, v}, static_cast<int>(source.size()));
      if (fresh) {
        source.push_back(v);
        const Eigen::RowVector3d p = target.V.row(v) + shift[piece];
        xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
      }
      tris.push_back(it->second);
    }
  }
  broken = mesh_from_lists(xyz, tris);
  std::vector<int> comp;
  const int pieces = vertex_components(broken, comp);
  REQUIRE(pieces >= 15);
  write_mesh(d / "broken.obj", broken);
  const auto rb = run("cagetransfer --cage " + (d / "cage.obj").string() + " --harmonic y --bands 3 --target " +
                          (d / "broken.obj").string() + " -o " + (d / "broken.ply").string() + " --report " +
                          (d / "rb.json").string() + " --quiet",
                      d.path());
  REQUIRE(rb.code == 0);
  const Eigen::VectorXd broken_labels = ply_column(d / "broken.ply", "label");
  Eigen::Index agree = 0;
  for (std::size_t i = 0; i < source.size(); ++i)
    agree += broken_labels(static_cast<Eigen::Index>(i)) == mesh_labels(source[i]);
  CHECK(agree >= static_cast<Eigen::Index>(0.99 * source.size()));
  // The pieces whose unbroken vertices hold one label hold one label broken too, and the report
  // counts them.
  std::map<int, std::set<int>> before, after;
  for (std::size_t i = 0; i < source.size(); ++i) {
    before[comp[i]].insert(static_cast<int>(mesh_labels(source[i])));
    after[comp[i]].insert(static_cast<int>(broken_labels(static_cast<Eigen::Index>(i))));
  }
  int single_before = 0, single_after = 0;
  for (int c = 0; c < pieces; ++c) single_before += before[c].size() == 1, single_after += after[c].size() == 1;
  CHECK(single_before >= 5);
  CHECK(single_after >= single_before - 1);
  rep = nlohmann::json::parse(test::read_bytes(d / "rb.json"));
  CHECK(rep["components"]["components"] == pieces);
  CHECK(rep["components"]["with_one_label"] == single_after);
}

TEST_CASE("cagetransfer colours a splat scene through the SH DC term and pools a Gaussian signal back",
          "[tools][transfer]") {
  test::TempDir d;
  const Mesh cage = test::sphere_cage(0.35);
  write_mesh(d / "cage.obj", cage);
  Rng rng(4);
  Gaussians g = test::random_gaussians(400, 2, rng);
  for (Eigen::Index i = 0; i < g.size(); ++i) g.means.row(i) *= 0.25f / std::max(1.0f, g.means.row(i).norm() / 2.5f);
  write_gaussians(d / "scene.ply", g);
  // The signal is the position itself; with --range -1,1 each channel maps to (p + 1) / 2, so the
  // DC coefficient is p / (2 C0).
  test::write_text(d / "xyz.csv", csv_of(cage.V, "x,y,z"));
  const auto r =
      run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / "xyz.csv").string() + " --target " +
              (d / "scene.ply").string() + " -o " + (d / "coloured.ply").string() + " --range -1,1 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const Gaussians c = read_gaussians(d / "coloured.ply");
  REQUIRE(c.size() == g.size());
  CHECK(c.means == g.means);
  CHECK(c.rotations == g.rotations);
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    for (int k = 0; k < 3; ++k) CHECK(c.sh(i, k) == Approx(g.means(i, k) / (2 * kShC0)).margin(2e-6));
    CHECK(c.sh.row(i).tail(c.sh.cols() - 3).cwiseAbs().maxCoeff() == 0.0f);
  }
  // A signal on the Gaussians pooled onto the cage: a linear one comes back close to linear.
  Eigen::MatrixXd lin(g.size(), 1);
  for (Eigen::Index i = 0; i < g.size(); ++i) lin(i, 0) = 1 + g.means(i, 0) - 2 * g.means(i, 2);
  test::write_text(d / "gs.csv", csv_of(lin, "f"));
  const auto p =
      run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / "gs.csv").string() + " --target " +
              (d / "scene.ply").string() + " --reverse --smoothness 0 -o " + (d / "cage_f.ply").string() + " --quiet",
          d.path());
  REQUIRE(p.code == 0);
  const Eigen::VectorXd f = ply_column(d / "cage_f.ply", "f");
  // Carried back to the Gaussians, the pooled signal reproduces what was pooled.
  const Eigen::MatrixXd again = transfer_to_points(cage, f, g.means.cast<double>());
  CHECK((again - lin).cwiseAbs().maxCoeff() < 1e-3);
}

TEST_CASE("cagetransfer refuses bad input with one line naming the file", "[tools][transfer]") {
  test::TempDir d;
  const Mesh cage = test::sphere_cage(0.35);
  write_mesh(d / "cage.obj", cage);
  write_mesh(d / "target.obj", inner_sphere());
  Mesh open = cage;
  open.F.conservativeResize(open.F.rows() - 1, 3);
  write_mesh(d / "open.obj", open);
  test::write_text(d / "short.csv", "1\n2\n3\n");
  test::write_text(d / "bad.csv", "a,b\n1,2\n3\n");
  std::string labels;
  for (Eigen::Index i = 0; i < cage.V.rows(); ++i) labels += i == 5 ? "1.5\n" : "1\n";
  test::write_text(d / "frac.csv", "label\n" + labels);
  test::write_text(d / "broken.json", "{\"values\": [1, 2");
  const std::string base =
      "cagetransfer --cage " + (d / "cage.obj").string() + " --target " + (d / "target.obj").string();
  struct Case {
    std::string args, expect;
  };
  const std::vector<Case> cases = {
      {" --signal " + (d / "short.csv").string() + " -o " + (d / "o.ply").string(),
       "short.csv: has 3 rows, but there are"},
      {" --signal " + (d / "bad.csv").string() + " -o " + (d / "o.ply").string(), "bad.csv: line 3 has 1 values"},
      {" --signal " + (d / "frac.csv").string() + " -o " + (d / "o.ply").string(), "frac.csv: row 5: label"},
      {" --signal " + (d / "broken.json").string() + " -o " + (d / "o.ply").string(), "broken.json: invalid JSON"},
      {" --harmonic y -o " + (d / "o.obj").string(), "o.obj: a mesh with a signal is written as .ply"},
      {" --harmonic y --reverse -o " + (d / "o.ply").string(), "--reverse needs one on the target"},
      {" --harmonic y --signal " + (d / "short.csv").string() + " -o " + (d / "o.ply").string(),
       "give one of --signal"},
      {" --harmonic y -o " + (d / "o.ply").string() + " --values " + (d / "v.txt").string(),
       "v.txt: --values is written as .csv or .json"},
      {" --harmonic y -o " + (d / "target.obj").string(), "target.obj"},
  };
  for (const Case& c : cases) {
    const auto r = run(base + c.args + " --quiet", d.path());
    INFO(c.args << "\n" << r.err);
    CHECK(r.code != 0);
    CHECK(r.err.find(c.expect) != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(!fs::exists(d / "o.ply"));
  }
  const auto r = run("cagetransfer --cage " + (d / "open.obj").string() + " --target " + (d / "target.obj").string() +
                         " --harmonic y -o " + (d / "o.ply").string() + " --quiet",
                     d.path());
  CHECK(r.code != 0);
  CHECK(r.err.find("open.obj: the cage must be a closed, manifold, outward triangle mesh") != std::string::npos);
}

TEST_CASE("CageNet's pipeline on the wild truck: cagebuild's proxy cage, bands on the cage, labels back on every part",
          "[tools][transfer][real]") {
  const fs::path truck = test::shared_data() / "meshes/truck.obj";
  if (!fs::exists(truck)) {
    WARN("skipped: " << truck << " not found");
    return;
  }
  test::TempDir d;
  REQUIRE(run("cagebuild " + truck.string() + " --vertices 400 -o " + (d / "cage.obj").string() + " --quiet", d.path())
              .code == 0);
  const auto r = run("cagetransfer --cage " + (d / "cage.obj").string() + " --harmonic x --bands 4 --target " +
                         truck.string() + " -o " + (d / "truck.ply").string() + " --cage-out " +
                         (d / "cage.ply").string() + " --report " + (d / "r.json").string() + " --quiet",
                     d.path());
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  // The proxy cage envelops the wild mesh: (almost) no vertex outside, so no extrapolation.
  CHECK(rep["target"]["outside_cage"].get<long long>() <= 3);
  // All four bands reach the truck.
  CHECK(rep["result"]["count_per_label"].size() == 4);
  // Most of the truck's ~50 components lie in one band and get one label whole.
  const long long comps = rep["components"]["components"], single = rep["components"]["with_one_label"];
  CHECK(comps >= 30);
  CHECK(single >= 0.6 * comps);
  // The labels follow the truck's length: each band's mean x increases.
  const Mesh m = read_mesh(truck);
  const Eigen::VectorXd l = ply_column(d / "truck.ply", "label");
  std::array<double, 4> sx{}, n{};
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) sx[static_cast<int>(l(i))] += m.V(i, 0), n[static_cast<int>(l(i))] += 1;
  for (int b = 0; b + 1 < 4; ++b) CHECK(sx[b] / n[b] < sx[b + 1] / n[b + 1]);
}

TEST_CASE("real data: a harmonic field from bulba's cage to its Gaussians and back", "[tools][transfer][real]") {
  const fs::path bulba = test::shared_data() / "splats/bulba.ply";
  if (!fs::exists(bulba)) {
    WARN("skipped: " << bulba << " not found");
    return;
  }
  test::TempDir d;
  REQUIRE(run("cagebuild " + bulba.string() + " --vertices 200 -o " + (d / "cage.obj").string() + " --quiet", d.path())
              .code == 0);
  const auto r =
      run("cagetransfer --cage " + (d / "cage.obj").string() + " --harmonic y --target " + bulba.string() + " -o " +
              (d / "bulba_field.spz").string() + " --values " + (d / "field.csv").string() + " --cage-out " +
              (d / "cage_field.ply").string() + " --report " + (d / "r.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const Gaussians g = read_gaussians(bulba);
  const Signal f = read_signal(d / "field.csv", g.size(), "Gaussians", false);
  // The field follows the scene's height, and stays in the cage's [0, 1] where the cage holds the
  // Gaussians (MVC weights are a partition of unity, positive inside a convex-ish cell).
  const Eigen::VectorXd y = g.means.col(1).cast<double>(), v = f.values.col(0);
  const double corr = ((v.array() - v.mean()) * (y.array() - y.mean())).sum() /
                      std::sqrt((v.array() - v.mean()).square().sum() * (y.array() - y.mean()).square().sum());
  CHECK(std::abs(corr) > 0.8);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  const long long outside = rep["target"]["outside_cage"];
  CHECK(outside < g.size() / 20);  // floaters the cage leaves out
  Eigen::Index in_range = 0;
  for (Eigen::Index i = 0; i < v.size(); ++i) in_range += v(i) >= -1e-9 && v(i) <= 1 + 1e-9;
  CHECK(in_range >= 0.95 * v.size());
  // The coloured scene is the scene with its colour replaced (SPZ: within its quantization).
  const Gaussians c = read_gaussians(d / "bulba_field.spz");
  REQUIRE(c.size() == g.size());
  CHECK((c.means - g.means).cwiseAbs().maxCoeff() < 1e-2f);
  CHECK(c.sh_degree == g.sh_degree);
  // Back onto the cage: the pooled field is close to the cage's own.
  const auto p = run("cagetransfer --cage " + (d / "cage.obj").string() + " --signal " + (d / "field.csv").string() +
                         " --target " + bulba.string() + " --reverse -o " + (d / "pooled.csv").string() + " --quiet",
                     d.path());
  REQUIRE(p.code == 0);
  const Mesh cage = read_mesh(d / "cage.obj");
  const Signal pooled = read_signal(d / "pooled.csv", cage.V.rows(), "cage vertices", false);
  const Eigen::VectorXd h = ply_column(d / "cage_field.ply", "harmonic");
  const double rms = std::sqrt((pooled.values.col(0) - h).squaredNorm() / h.size());
  CHECK(rms < 0.1);
}

TEST_CASE("CageNet's pipeline on the wild ogre: height bands reach both legs alike", "[tools][transfer][real]") {
  const fs::path ogre = test::shared_data() / "meshes/ogre.obj";
  if (!fs::exists(ogre)) {
    WARN("skipped: " << ogre << " not found");
    return;
  }
  test::TempDir d;
  REQUIRE(run("cagebuild " + ogre.string() + " --vertices 600 -o " + (d / "cage.obj").string() + " --quiet", d.path())
              .code == 0);
  const auto r =
      run("cagetransfer --cage " + (d / "cage.obj").string() + " --harmonic y --bands 5 --target " + ogre.string() +
              " -o " + (d / "ogre.ply").string() + " --report " + (d / "r.json").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  const auto rep = nlohmann::json::parse(test::read_bytes(d / "r.json"));
  CHECK(rep["target"]["outside_cage"].get<long long>() <= 60);  // 0 measured; ≤ 0.1 %
  CHECK(rep["result"]["count_per_label"].size() == 5);
  const long long comps = rep["components"]["components"], single = rep["components"]["with_one_label"];
  CHECK(comps >= 40);
  CHECK(single >= 0.8 * comps);  // 43 of 44 measured
  const Mesh m = read_mesh(ogre);
  const Eigen::VectorXd l = ply_column(d / "ogre.ply", "label");
  std::array<double, 5> sy{}, n{};
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) sy[static_cast<int>(l(i))] += m.V(i, 1), n[static_cast<int>(l(i))] += 1;
  for (int b = 0; b + 1 < 5; ++b) CHECK(sy[b] / n[b] < sy[b + 1] / n[b + 1]);
  // Both feet start at the bottom: the lowest band holds vertices on both sides of the body's
  // middle (x), in similar numbers.
  const double mid = 0.5 * (m.V.col(0).minCoeff() + m.V.col(0).maxCoeff());
  double left = 0, right = 0;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    if (l(i) == 0) (m.V(i, 0) < mid ? left : right) += 1;
  CHECK(std::min(left, right) > 0.5 * std::max(left, right));
}
