// cagetransfer: carry a per-vertex signal from a clean cage to a wild mesh or a splat scene
// through generalized barycentric coordinates, or pool one back ([cagenet]).
#include <sd/core/coords/signal.h>
#include <sd/core/coords/transfer.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/spatial.h>
#include <sd/splat/scene_io.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <set>

#include "support/cli.h"
#include "support/paths.h"
#include "support/report.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// A target: a mesh's vertices or a scene's centres.
struct Target {
  bool splats = false;
  Mesh mesh;
  Gaussians gaussians;
  Eigen::MatrixX3d points;
};

Target read_target(const std::string& path) {
  Target t;
  const std::string ext = lower_extension(path);
  t.splats = ext == ".ply" ? is_gaussian_ply(path) : is_scene_path(path);
  if (t.splats) {
    t.gaussians = tools::doing("reading " + path, [&] { return read_gaussians(path); });
    if (t.gaussians.size() == 0) throw InvalidInput(path + ": the scene has no Gaussians");
    t.points = t.gaussians.means.cast<double>();
  } else {
    t.mesh = tools::doing("reading " + path, [&] { return read_mesh(path); });
    if (t.mesh.V.rows() == 0) throw InvalidInput(path + ": the mesh has no vertices");
    t.points = t.mesh.V;
  }
  return t;
}

// Pools labels: one-hot vectors pooled, each cage vertex taking the largest.
Signal pool_labels(const Mesh& cage, const Eigen::MatrixX3d& points, const Signal& s, double smoothness,
                   TransferCoords coords) {
  Eigen::MatrixXd onehot = Eigen::MatrixXd::Zero(points.rows(), s.classes);
  for (Eigen::Index i = 0; i < points.rows(); ++i) onehot(i, static_cast<Eigen::Index>(s.values(i, 0))) = 1;
  const Eigen::MatrixXd pooled = pool_to_cage(cage, points, onehot, smoothness, coords);
  std::vector<int> labels(static_cast<std::size_t>(cage.V.rows()));
  for (Eigen::Index v = 0; v < pooled.rows(); ++v) {
    Eigen::Index best = 0;
    pooled.row(v).maxCoeff(&best);
    labels[static_cast<std::size_t>(v)] = static_cast<int>(best);
  }
  return label_signal(labels, s.classes);
}

// Writes a mesh coloured by a signal (.ply), or the values alone (.csv, .json).
void write_mesh_signal(const std::string& path, const Mesh& mesh, const Signal& s, const Eigen::MatrixX3d& colours) {
  const std::string ext = lower_extension(path);
  if (ext == ".csv" || ext == ".json") return write_signal(path, s);
  if (ext != ".ply")
    throw InvalidInput(
        path +
        ": a mesh with a signal is written as .ply (vertex colours and properties), or the values as .csv or .json");
  VertexAttributes a;
  a.names = s.names;
  a.values = s.values;
  // Names the PLY already uses get a prefix; a name taken twice then (a signal with columns 'x' and
  // 'signal_x') a number, so that every property is written once and reads back.
  std::set<std::string> used;
  for (auto& n : a.names) {
    if (n == "x" || n == "y" || n == "z" || n == "red" || n == "green" || n == "blue") n = "signal_" + n;
    const std::string base = n;
    for (int k = 2; !used.insert(n).second; ++k) n = base + "_" + std::to_string(k);
  }
  write_ply_mesh(path, mesh, colours, a);
}

nlohmann::json signal_json(const Signal& s) {
  nlohmann::json j = {{"columns", s.values.cols()}, {"names", s.names}, {"labels", s.labels}};
  if (s.labels) {
    std::map<int, long long> count;
    for (Eigen::Index i = 0; i < s.values.rows(); ++i) ++count[static_cast<int>(s.values(i, 0))];
    j["classes"] = s.classes;
    nlohmann::json c = nlohmann::json::object();
    for (const auto& [l, n] : count) c[std::to_string(l)] = n;
    j["count_per_label"] = c;
  } else {
    std::vector<double> mn, mx;
    for (Eigen::Index k = 0; k < s.values.cols(); ++k)
      mn.push_back(s.values.col(k).minCoeff()), mx.push_back(s.values.col(k).maxCoeff());
    j["min"] = mn;
    j["max"] = mx;
  }
  return j;
}

// Per connected component of a mesh target, whether all its vertices got one label.
nlohmann::json component_labels(const Mesh& mesh, const Signal& s) {
  std::vector<int> comp;
  const int n = vertex_components(mesh, comp);
  std::vector<int> first(static_cast<std::size_t>(n), -1);
  std::vector<char> mixed(static_cast<std::size_t>(n), 0), used(static_cast<std::size_t>(n), 0);
  std::vector<char> referenced(static_cast<std::size_t>(mesh.V.rows()), 0);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) referenced[static_cast<std::size_t>(mesh.F(f, k))] = 1;
  for (Eigen::Index v = 0; v < mesh.V.rows(); ++v) {
    if (!referenced[static_cast<std::size_t>(v)]) continue;
    const auto c = static_cast<std::size_t>(comp[static_cast<std::size_t>(v)]);
    const int l = static_cast<int>(s.values(v, 0));
    used[c] = 1;
    if (first[c] < 0)
      first[c] = l;
    else if (first[c] != l)
      mixed[c] = 1;
  }
  long long components = 0, single = 0;
  for (int c = 0; c < n; ++c)
    if (used[static_cast<std::size_t>(c)]) ++components, single += !mixed[static_cast<std::size_t>(c)];
  return {{"components", components}, {"with_one_label", single}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Carry a per-vertex signal (scalars, vectors, labels) from a clean cage to a mesh's vertices or a splat scene's "
      "centres through generalized barycentric coordinates, or pool one back onto the cage with --reverse "
      "(CageNet's transfer operator, Edelstein et al. 2025)."};
  std::string cage_path, signal_path, target_path, output, values_out, cage_out, report_path, coords_name = "mvc",
                                                                                              harmonic, range;
  int bands = 0;
  bool reverse = false, as_labels = false, quiet = false;
  double smoothness = -1;  // by kind: 0.01 for values, 0.1 for labels
  app.add_option("--cage", cage_path, "the cage: a closed, manifold, outward triangle mesh")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option(
         "--signal", signal_path,
         "the signal: one row per cage vertex (per target vertex or Gaussian with --reverse); .csv (numbers, "
         "optional header; a single column 'label' is labels), .json ([v,...], [[...],...], {\"labels\": [...]}, "
         "{\"values\": ..., \"names\": [...]}) or .ply (vertex properties; 'label' alone if present)")
      ->check(CLI::ExistingFile);
  app.add_option(
      "--harmonic", harmonic,
      "instead of --signal: solve a harmonic field on the cage, 0 at its lowest vertex along this axis and 1 at "
      "its highest (x, y, z, -x, -y, -z or a,b,c)");
  app.add_option("--bands", bands, "with --harmonic: cut the field into this many bands and transfer the band labels")
      ->check(CLI::Range(1, kMaxClasses));
  app.add_option("--target", target_path, "mesh (.obj .off .ply .stl) or splat scene (.ply .splat .spz .sog)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option(
         "-o,--out", output,
         "output: the target coloured by the signal (mesh: .ply with vertex colours and the signal as properties; "
         "scene: any scene format, colour in the SH DC term, higher bands zeroed), or the values as .csv/.json; "
         "with --reverse the cage (.ply) or its values")
      ->required();
  app.add_option("--values", values_out, "also write the transferred values here (.csv or .json)");
  app.add_option("--cage-out", cage_out,
                 "also write the cage coloured by its signal here (.ply), for a side-by-side look");
  app.add_option("--coords", coords_name,
                 "mvc (reproduces constant and linear signals, inside and out) or green (the vertex part of Green "
                 "coordinates: constants inside, fading to 0 outside)")
      ->check(CLI::IsMember({"mvc", "green"}));
  app.add_flag("--reverse", reverse,
               "pool a signal on the target back onto the cage (least squares with a smoothness term)");
  app.add_option("--smoothness", smoothness,
                 "--reverse: the relative weight of the cage Laplacian term (default 0.01 for values, 0.1 for labels: "
                 "one-hot labels jump, and a deep target leaves the cage's vertices between bands loosely determined)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_flag("--labels", as_labels, "read a one-column signal as integer labels (carried one-hot, argmax)");
  app.add_option("--range", range, "colour range lo,hi of a scalar signal (default: its min and max)");
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("cagetransfer", argc, argv, app, [&]() -> int {
    const auto t0 = std::chrono::steady_clock::now();
    if (signal_path.empty() == harmonic.empty()) throw InvalidInput("give one of --signal FILE and --harmonic AXIS");
    if (bands && harmonic.empty()) throw InvalidInput("--bands goes with --harmonic");
    if (reverse && !harmonic.empty())
      throw InvalidInput("--harmonic makes a signal on the cage; --reverse needs one on the target (--signal)");
    if (reverse && !cage_out.empty())
      throw InvalidInput("with --reverse the cage is the output (-o); --cage-out is for the forward transfer");
    double lo = std::numeric_limits<double>::quiet_NaN(), hi = lo;
    if (!range.empty()) {
      const auto r = tools::parse_numbers(range, "--range");
      if (r.size() != 2 || !(r[1] > r[0])) throw InvalidInput("--range: give lo,hi with hi > lo");
      lo = r[0], hi = r[1];
    }
    // Output kinds checked before any work.
    auto is_values = [](const std::string& p) {
      const std::string e = lower_extension(p);
      return e == ".csv" || e == ".json";
    };
    if (!values_out.empty() && !is_values(values_out))
      throw InvalidInput(values_out + ": --values is written as .csv or .json");
    if (!cage_out.empty() && lower_extension(cage_out) != ".ply")
      throw InvalidInput(cage_out + ": --cage-out is written as .ply");
    tools::PathPlan paths;
    paths.read("--cage", cage_path);
    paths.read("--signal", signal_path);
    paths.read("--target", target_path);
    paths.write("-o", output);
    paths.write("--values", values_out);
    paths.write("--cage-out", cage_out);
    paths.write("--report", report_path);
    paths.check();
    const TransferCoords coords = coords_name == "green" ? TransferCoords::Green : TransferCoords::Mvc;

    const Mesh cage = tools::doing("reading " + cage_path, [&] { return read_mesh(cage_path); });
    const MeshReport cr = check_mesh(cage);
    if (!cr.is_closed_outward_manifold())
      throw InvalidInput(cage_path + ": the cage must be a closed, manifold, outward triangle mesh (" + cr.summary() +
                         ")");
    Target target = read_target(target_path);
    if (!is_values(output) && (reverse || !target.splats) && lower_extension(output) != ".ply")
      throw InvalidInput(
          output +
          ": a mesh with a signal is written as .ply (vertex colours and properties), or the values as .csv or .json");
    if (!is_values(output) && !reverse && target.splats && scene_format_name(output).empty())
      throw InvalidInput(
          output +
          ": a coloured scene is written as .ply, .compressed.ply, .spz or .splat, or the values as .csv or .json");
    const Eigen::Index n = target.points.rows();
    const std::string rows_name = target.splats ? "Gaussians in " + target_path : "vertices in " + target_path;

    // Points outside the cage: MVC extrapolates there, Green fades to zero.
    const MeshIndex index(cage);
    const long long outside = tbb::parallel_reduce(
        tbb::blocked_range<Eigen::Index>(0, n, 1024), 0LL,
        [&](const tbb::blocked_range<Eigen::Index>& r, long long acc) {
          for (Eigen::Index i = r.begin(); i != r.end(); ++i) acc += !index.inside(target.points.row(i).transpose());
          return acc;
        },
        std::plus<>());

    nlohmann::json rj;
    rj["cage"] = {{"path", cage_path}, {"vertices", cage.V.rows()}, {"faces", cage.F.rows()}};
    rj["target"] = {
        {"path", target_path}, {"kind", target.splats ? "splats" : "mesh"}, {"points", n}, {"outside_cage", outside}};
    rj["coords"] = coords_name;
    rj["direction"] = reverse ? "target to cage" : "cage to target";
    if (outside > 0 && !quiet)
      std::fprintf(stderr, "cagetransfer: %lld of %lld target points lie outside the cage (%s there)\n", outside,
                   static_cast<long long>(n),
                   coords == TransferCoords::Mvc ? "MVC extrapolates" : "Green's weights fade to 0");

    const auto tt = std::chrono::steady_clock::now();
    Signal in, out;
    if (reverse) {
      in = read_signal(signal_path, n, rows_name, as_labels);
      if (smoothness < 0) smoothness = in.labels ? 0.1 : 0.01;
      if (!quiet)
        std::fprintf(stderr, "cagetransfer: pooling %lld rows of %lld column(s) onto %lld cage vertices\n",
                     static_cast<long long>(n), static_cast<long long>(in.values.cols()),
                     static_cast<long long>(cage.V.rows()));
      out = in.labels ? pool_labels(cage, target.points, in, smoothness, coords) : [&] {
        Signal s;
        s.names = in.names;
        s.values = pool_to_cage(cage, target.points, in.values, smoothness, coords);
        return s;
      }();
      rj["smoothness"] = smoothness;
    } else {
      if (!harmonic.empty()) {
        const Eigen::VectorXd h = harmonic_height(cage, tools::parse_vec3(harmonic, "--harmonic"));
        if (bands) {
          in = label_signal(field_bands(h, bands), bands);
        } else {
          in.names = {"harmonic"};
          in.values = h;
        }
        rj["harmonic"] = {{"axis", harmonic}, {"bands", bands}};
      } else {
        in = read_signal(signal_path, cage.V.rows(), "vertices in the cage " + cage_path, as_labels);
      }
      if (!quiet)
        std::fprintf(stderr, "cagetransfer: carrying %lld column(s) from %lld cage vertices to %lld %s\n",
                     static_cast<long long>(in.values.cols()), static_cast<long long>(cage.V.rows()),
                     static_cast<long long>(n), target.splats ? "Gaussians" : "vertices");
      if (in.labels) {
        std::vector<int> l(static_cast<std::size_t>(in.values.rows()));
        for (Eigen::Index i = 0; i < in.values.rows(); ++i)
          l[static_cast<std::size_t>(i)] = static_cast<int>(in.values(i, 0));
        out = label_signal(transfer_labels(cage, l, in.classes, target.points, coords), in.classes);
      } else {
        out.names = in.names;
        out.values = transfer_to_points(cage, in.values, target.points, coords);
      }
    }
    const double transfer_seconds = seconds_since(tt);
    rj["signal"] = signal_json(in);
    rj["result"] = signal_json(out);
    rj["transfer_seconds"] = transfer_seconds;

    // Colours: the same range for input and output, so both sides read alike.
    double clo = lo, chi = hi;
    signal_colours(in, clo, chi);
    const Eigen::MatrixX3d colours = signal_colours(out, clo, chi);
    rj["colour_range"] = {clo, chi};

    if (reverse) {
      write_mesh_signal(output, cage, out, colours);
    } else if (target.splats) {
      const std::string ext = lower_extension(output);
      if (ext == ".csv" || ext == ".json") {
        write_signal(output, out);
      } else {
        Gaussians g = std::move(target.gaussians);
        for (Eigen::Index i = 0; i < g.size(); ++i)
          for (int c = 0; c < 3; ++c) g.sh(i, c) = static_cast<float>((colours(i, c) - 0.5) / kShC0);
        g.sh.rightCols(g.sh.cols() - 3).setZero();
        const WriteSummary w = tools::write_scene(output, g, "cagetransfer", quiet);
        rj["written"] = w;
      }
    } else {
      write_mesh_signal(output, target.mesh, out, colours);
      if (out.labels) rj["components"] = component_labels(target.mesh, out);
    }
    if (!values_out.empty()) write_signal(values_out, out);
    if (!cage_out.empty()) {
      write_mesh_signal(cage_out, cage, in, signal_colours(in, clo, chi));
    }
    rj["seconds"] = seconds_since(t0);
    if (!report_path.empty()) tools::write_report(report_path, rj);
    if (!quiet) {
      std::fprintf(stderr, "cagetransfer: %s in %.2f s -> %s", reverse ? "pooled" : "transferred", transfer_seconds,
                   output.c_str());
      if (rj.contains("components"))
        std::fprintf(stderr, " (%lld of %lld components got one label)",
                     rj["components"]["with_one_label"].get<long long>(),
                     rj["components"]["components"].get<long long>());
      std::fprintf(stderr, "\n");
    }
    return 0;
  });
}
