// makescene: deterministic generator of the bundled demo scene. Reads a figure description
// (scenes/creature.json: ellipsoids and tapered capsules, smoothly united), meshes the implicit
// surface (closed, manifold) and samples flat Gaussians on it with per-part colours, stripes and
// a view-dependent SH band-1 sheen. Writes the 3DGS PLY and the mesh it was sampled from.
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/mesh.h>
#include <sd/core/mesh/sampling.h>
#include <sd/core/rng.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/sh.h>

#include <Eigen/Geometry>

#include "cli.h"
#include "progress.h"

#include <chrono>
#include <cstdio>
#include <map>

namespace fs = std::filesystem;
using namespace sd;
using nlohmann::json;

namespace {

struct Primitive {
  int part = 0;
  bool ellipsoid = true;
  Eigen::Vector3d c, r;       // ellipsoid centre, radii
  Eigen::Vector3d a, b;       // capsule ends
  double ra = 0, rb = 0;      // capsule radii
  double sdf(const Eigen::Vector3d& p) const {
    if (ellipsoid) {
      const Eigen::Vector3d q = p - c;
      const double k0 = (q.array() / r.array()).matrix().norm();
      const double k1 = (q.array() / (r.array() * r.array())).matrix().norm();
      return k1 > 0 ? k0 * (k0 - 1.0) / k1 : -r.minCoeff();
    }
    const Eigen::Vector3d ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (p - (a + t * ab)).norm() - (ra + t * (rb - ra));
  }
  void bounds(Eigen::Vector3d& lo, Eigen::Vector3d& hi) const {
    if (ellipsoid) {
      lo = lo.cwiseMin(c - r);
      hi = hi.cwiseMax(c + r);
    } else {
      const double m = std::max(ra, rb);
      lo = lo.cwiseMin(Eigen::Vector3d(a.cwiseMin(b).array() - m));
      hi = hi.cwiseMax(Eigen::Vector3d(a.cwiseMax(b).array() + m));
    }
  }
};

struct Part {
  std::string name;
  Eigen::Vector3d colour{0.5, 0.5, 0.5}, stripe{0.5, 0.5, 0.5};
  double stripe_frequency = 0, shininess = 0.12;
};

Eigen::Vector3d vec3(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) throw InvalidInput(where + ": expected a list of 3 numbers");
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) {
    if (!j[k].is_number()) throw InvalidInput(where + ": expected numbers");
    v(k) = j[k].get<double>();
  }
  return v;
}

double smin(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Generate the bundled demo scene: a 3DGS PLY sampled on a closed implicit figure, plus that mesh."};
  std::string recipe, out_ply, out_mesh, report_path;
  long gaussians = 0;
  bool quiet = false;
  app.add_option("recipe", recipe, "figure description (JSON), e.g. scenes/creature.json")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--out", out_ply, "output scene .ply")->required();
  app.add_option("--mesh", out_mesh, "output mesh .obj (default: the scene path with .obj)");
  app.add_option("--gaussians", gaussians, "override the recipe's Gaussian count")->check(CLI::Range(1L, 50000000L));
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("makescene", argc, argv, app, [&]() -> int {
   try {
    const auto t0 = std::chrono::steady_clock::now();
    json j;
    try {
      j = json::parse(read_text_file(recipe));
    } catch (const json::exception& e) {
      throw InvalidInput(recipe + ": invalid JSON: " + e.what());
    }
    std::vector<Part> parts;
    std::map<std::string, int> part_id;
    if (!j.contains("parts") || !j["parts"].is_object()) throw InvalidInput(recipe + ": missing 'parts' object");
    for (auto& [name, pj] : j["parts"].items()) {
      Part p;
      p.name = name;
      if (pj.contains("colour")) p.colour = vec3(pj["colour"], recipe + ": part " + name + ": colour");
      p.stripe = pj.contains("stripe_colour") ? vec3(pj["stripe_colour"], recipe + ": part " + name) : p.colour;
      p.stripe_frequency = pj.value("stripe_frequency", 0.0);
      p.shininess = pj.value("shininess", 0.12);
      part_id[name] = static_cast<int>(parts.size());
      parts.push_back(p);
    }
    std::vector<Primitive> prims;
    if (!j.contains("primitives") || !j["primitives"].is_array() || j["primitives"].empty())
      throw InvalidInput(recipe + ": missing 'primitives' list");
    for (std::size_t k = 0; k < j["primitives"].size(); ++k) {
      const json& q = j["primitives"][k];
      const std::string where = recipe + ": primitive " + std::to_string(k);
      Primitive p;
      const std::string part = q.value("part", "");
      if (!part_id.count(part)) throw InvalidInput(where + ": unknown part '" + part + "'");
      p.part = part_id[part];
      const std::string type = q.value("type", "");
      if (type == "ellipsoid") {
        p.c = vec3(q.at("centre"), where + ": centre");
        p.r = vec3(q.at("radii"), where + ": radii");
        if (!(p.r.minCoeff() > 0)) throw InvalidInput(where + ": radii must be positive");
      } else if (type == "capsule") {
        p.ellipsoid = false;
        p.a = vec3(q.at("a"), where + ": a");
        p.b = vec3(q.at("b"), where + ": b");
        p.ra = q.value("ra", 0.0);
        p.rb = q.value("rb", 0.0);
        if (!(p.ra > 0 && p.rb > 0) || (p.a - p.b).norm() == 0) throw InvalidInput(where + ": bad capsule");
      } else {
        throw InvalidInput(where + ": type must be 'ellipsoid' or 'capsule'");
      }
      prims.push_back(p);
    }
    const double blend = j.value("blend", 0.05), step = j.value("grid_step", 0.02);
    const long count = gaussians > 0 ? gaussians : j.value("gaussians", 100000L);
    const int degree = j.value("sh_degree", 1);
    const std::uint64_t seed = j.value("seed", 1);
    if (!(blend > 0) || !(step >= 1e-3) || degree < 1 || degree > 3 || count <= 0 || count > 50000000)
      throw InvalidInput(recipe + ": need blend > 0, grid_step >= 0.001, sh_degree 1..3, 0 < gaussians <= 5e7");

    auto field = [&](const Eigen::Vector3d& p) {
      double d = prims[0].sdf(p);
      for (std::size_t k = 1; k < prims.size(); ++k) d = smin(d, prims[k].sdf(p), blend);
      return d;
    };
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = Eigen::Vector3d::Constant(-1e30);
    for (const auto& p : prims) p.bounds(lo, hi);
    lo.array() -= blend + 3 * step;
    hi.array() += blend + 3 * step;
    if (!quiet) std::fprintf(stderr, "makescene: meshing the figure (grid step %.3g)\n", step);
    const Mesh mesh = mesh_implicit(field, lo, hi, step);

    // Surface area → Gaussian footprint so neighbours overlap.
    double area = 0;
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
      area += 0.5 * (mesh.V.row(mesh.F(f, 1)) - mesh.V.row(mesh.F(f, 0)))
                        .cross(mesh.V.row(mesh.F(f, 2)) - mesh.V.row(mesh.F(f, 0))).norm();
    const double spacing = std::sqrt(area / count);
    const SurfaceSamples s = sample_surface(mesh, static_cast<std::size_t>(count), seed);

    Gaussians g;
    g.resize(count, degree);
    g.comments = {"generated by splatdeform makescene from " + fs::path(recipe).filename().string(), "Y axis up"};
    ExtraProperty nx{"nx", PlyType::Float32, std::vector<double>(count)}, ny = nx, nz = nx;
    ny.name = "ny";
    nz.name = "nz";
    ExtraProperty part_label{"part", PlyType::UInt8, std::vector<double>(count)};
    Rng rng(seed * 7919 + 1);
    tools::Progress progress("gaussians", static_cast<std::size_t>(count), quiet, "splats");
    const double c1 = kShC1;
    for (long i = 0; i < count; ++i) {
      const Eigen::Vector3d p = s.points.row(i).transpose();
      const Eigen::Vector3d n = s.normals.row(i).transpose();
      int best = 0;
      double bd = 1e30;
      for (std::size_t k = 0; k < prims.size(); ++k) {
        const double d = prims[k].sdf(p);
        if (d < bd) { bd = d; best = static_cast<int>(k); }
      }
      const Part& part = parts[prims[best].part];
      Eigen::Vector3d colour = part.colour;
      if (part.stripe_frequency > 0) {
        const double w = std::sin(part.stripe_frequency * (p.x() + 0.35 * p.y()));
        const double t = std::clamp((w - 0.35) * 4.0, 0.0, 1.0);
        colour = (1 - t) * colour + t * part.stripe;
      }
      // Baked soft key light from above-front plus ambient, so the figure reads as 3D even at SH 0.
      const Eigen::Vector3d light = Eigen::Vector3d(0.35, 0.85, 0.4).normalized();
      colour *= 0.55 + 0.5 * std::max(0.0, n.dot(light)) + 0.1 * std::max(0.0, -n.y());
      colour *= 1.0 + 0.04 * rng.normal();
      for (int c = 0; c < 3; ++c) {
        g.sh(i, c) = static_cast<float>((std::clamp(colour(c), 0.0, 1.0) - 0.5) / kShC0);
        // Band 1 = −k (d·n): brighter where the surface faces the viewer (view-dependent).
        g.sh(i, 3 * 1 + c) = static_cast<float>(part.shininess * n.y() / c1);
        g.sh(i, 3 * 2 + c) = static_cast<float>(-part.shininess * n.z() / c1);
        g.sh(i, 3 * 3 + c) = static_cast<float>(part.shininess * n.x() / c1);
      }
      // Flat disc in the tangent plane, random in-plane orientation and anisotropy.
      Eigen::Vector3d t1 = n.cross(std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).normalized();
      const double phi = rng.uniform(0, 2 * M_PI);
      t1 = std::cos(phi) * t1 + std::sin(phi) * n.cross(t1);
      const Eigen::Vector3d t2 = n.cross(t1);
      Eigen::Matrix3d frame;
      frame << t1, t2, n;
      const Eigen::Quaterniond q(frame);
      const double aniso = std::exp(0.25 * rng.normal());
      const double sigma = 0.62 * spacing;
      g.means.row(i) = p.cast<float>().transpose();
      g.rotations.row(i) << static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z());
      g.log_scales.row(i) << static_cast<float>(std::log(sigma * aniso)), static_cast<float>(std::log(sigma / aniso)),
          static_cast<float>(std::log(0.12 * sigma));
      g.opacity_logits(i) = logit(0.92f);
      nx.values[i] = n.x();
      ny.values[i] = n.y();
      nz.values[i] = n.z();
      part_label.values[i] = prims[best].part;
      if ((i & 4095) == 0) progress.update(static_cast<std::size_t>(i));
    }
    progress.finish();
    g.extras = {nx, ny, nz, part_label};
    write_gaussians(out_ply, g);
    const fs::path mesh_path = out_mesh.empty() ? fs::path(out_ply).replace_extension(".obj") : fs::path(out_mesh);
    write_obj(mesh_path, mesh);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!quiet)
      std::fprintf(stderr, "makescene: %ld Gaussians (SH %d) -> %s, mesh %ld vertices / %ld faces -> %s (%.1f s)\n", count,
                   degree, out_ply.c_str(), static_cast<long>(mesh.V.rows()), static_cast<long>(mesh.F.rows()),
                   mesh_path.string().c_str(), secs);
    if (!report_path.empty())
      tools::write_report(report_path, {{"scene", out_ply}, {"mesh", mesh_path.string()}, {"gaussians", count},
                                        {"sh_degree", degree}, {"mesh_vertices", mesh.V.rows()},
                                        {"mesh_faces", mesh.F.rows()}, {"surface_area", area}, {"seconds", secs}});
    return 0;
   } catch (const json::exception& e) {
    throw InvalidInput(recipe + ": " + e.what());  // a value of the wrong type in the recipe
   }
  });
}
