// gridbench: how well a grid of exactly bound nodes stands in for per-Gaussian cage coordinates
// (the warp-grid binding of the issue "Deformation at interactive speed"). For a scene, its cage
// (the splat cage builder's) and a 30° bend of it, the deformed centre x' and Jacobian J of
// sampled Gaussians inside the cage are interpolated from grid nodes by two schemes and compared
// with the exact mean value map:
//   trilinear  the node displacements d and node Jacobians J, each interpolated trilinearly
//              (continuous, not differentiated: J is not the derivative of x'); a node stores
//              c_j and ∇c_j, 16 bytes per cage vertex;
//   cubic      the cubic B-spline quasi-interpolant of the node displacements (coefficients
//              (−d_{i−1} + 8 d_i − d_{i+1})/6 per axis, exact for cubic polynomials, error O(h⁴)),
//              J its derivative (O(h³)); a node stores c_j only, 4 bytes per cage vertex.
// Per grid resolution (cells along the box's longest side): the nodes needed, the memory those
// nodes' coordinates take for this cage, and the position error |Δx'| / cage diagonal and the
// Jacobian error ‖ΔJ‖_F / ‖J‖_F (median, 99th percentile, max), over all samples and over those
// whose interpolation support lies inside the cage (where a grid binding would interpolate; the
// others keep exact coordinates), with the share of samples within 1e-5 and 1e-4.
#include <sd/core/coords/grid_binding.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <unordered_map>

#include "bench_cages.h"
#include "support/cli.h"
#include "support/paths.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

struct MapAt {
  Eigen::Vector3d d = Eigen::Vector3d::Zero();  // x' − x
  Eigen::Matrix3d J = Eigen::Matrix3d::Identity();
  bool inside = false;
};

// The exact mean value map of the cage displacement `delta` at x.
MapAt exact_map(const MvcEvaluator& mvc, const Eigen::MatrixX3d& delta, const Eigen::Vector3d& x,
                MvcEvaluator::Scratch& s, std::vector<double>& w, std::vector<double>& g) {
  const Eigen::Index nv = delta.rows();
  w.resize(static_cast<std::size_t>(nv));
  g.resize(3 * static_cast<std::size_t>(nv));
  MapAt m;
  m.inside = mvc.evaluate(x, w.data(), g.data(), s, true) > 0.75;
  for (Eigen::Index j = 0; j < nv; ++j) {
    const Eigen::Vector3d dj = delta.row(j).transpose();
    m.d += w[static_cast<std::size_t>(j)] * dj;
    m.J += dj * Eigen::Map<const Eigen::RowVector3d>(g.data() + 3 * j);
  }
  return m;
}

using Key = std::int64_t;
Key key(int i, int j, int k) {
  return (static_cast<Key>(i + 4096) << 40) | (static_cast<Key>(j + 4096) << 20) | static_cast<Key>(k + 4096);
}

struct Errors {
  std::vector<double> pos, jac;
  void add(double p, double j) { pos.push_back(p), jac.push_back(j); }
  static double at(std::vector<double> v, double q) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  }
  double within(double pt, double jt) const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < pos.size(); ++i) n += pos[i] <= pt && jac[i] <= jt;
    return pos.empty() ? 0 : static_cast<double>(n) / static_cast<double>(pos.size());
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Measure grid interpolation of cage coordinates against the exact map (warp-grid binding design)."};
  std::string scene_path = "../shared/data/splats/bulba.ply", report_path;
  int vertices = 300, samples = 20000;
  std::vector<int> resolutions = {8, 16, 32, 64};
  app.add_option("--scene", scene_path, "the scene (its cage is built with --vertices)");
  app.add_option("--vertices", vertices, "cage vertices")->check(CLI::Range(8, 100000));
  app.add_option("--samples", samples, "Gaussians sampled inside the cage")->check(CLI::Range(100, 10000000));
  app.add_option("--cells", resolutions, "grid resolutions: cells along the box's longest side")
      ->check(CLI::Range(2, 512));
  app.add_option("--report", report_path, "write a JSON report here");
  return tools::run_tool("gridbench", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    paths.read("--scene", scene_path);
    paths.write("--report", report_path);
    paths.check();
    const Gaussians scene = read_gaussians(scene_path);
    SplatCageOptions co;
    co.cage.simplify.target_vertices = vertices;
    const Mesh cage = build_splat_cage(scene, co).cage;
    const Mesh target = bench::bent(cage, 30);
    const Eigen::MatrixX3d delta = target.V - cage.V;
    const MvcEvaluator mvc(cage);
    const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();

    // Samples: every k-th Gaussian, those inside the cage kept, with their exact map.
    const Eigen::Index n = scene.size(), stride = std::max<Eigen::Index>(1, n / (2 * samples));
    std::vector<Eigen::Vector3d> xs;
    for (Eigen::Index i = 0; i < n && static_cast<int>(xs.size()) < 2 * samples; i += stride)
      xs.push_back(scene.means.row(i).cast<double>().transpose());
    std::vector<MapAt> ex(xs.size());
    tbb::parallel_for(std::size_t(0), xs.size(), [&](std::size_t i) {
      thread_local MvcEvaluator::Scratch s;
      thread_local std::vector<double> w, g;
      ex[i] = exact_map(mvc, delta, xs[i], s, w, g);
    });
    std::vector<std::size_t> keep;
    for (std::size_t i = 0; i < xs.size() && static_cast<int>(keep.size()) < samples; ++i)
      if (ex[i].inside) keep.push_back(i);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (std::size_t i : keep) lo = lo.cwiseMin(xs[i]), hi = hi.cwiseMax(xs[i]);
    std::printf(
        "gridbench: %s, %lld Gaussians, cage of %lld vertices (diagonal %.3g), a 30° bend; %zu samples inside\n",
        fs::path(scene_path).filename().string().c_str(), static_cast<long long>(n),
        static_cast<long long>(cage.V.rows()), diag, keep.size());
    std::printf("%-9s %5s %8s %9s | %-6s %9s %9s %9s | %9s %9s %9s | %7s %7s\n", "scheme", "cells", "nodes", "node MiB",
                "where", "pos p50", "pos p99", "pos max", "jac p50", "jac p99", "jac max", "<=1e-5", "<=1e-4");
    nlohmann::json rows = nlohmann::json::array();
    for (const int cells : resolutions) {
      const double h = (hi - lo).maxCoeff() / cells;
      // The nodes every sample needs: 2³ for trilinear, 6³ for the cubic quasi-interpolant.
      std::unordered_map<Key, std::size_t> index;
      std::vector<std::array<int, 3>> nodes;
      std::vector<std::array<int, 3>> cell(keep.size());
      std::vector<Eigen::Vector3d> frac(keep.size());
      for (std::size_t s = 0; s < keep.size(); ++s) {
        const Eigen::Vector3d u = (xs[keep[s]] - lo) / h;
        for (int a = 0; a < 3; ++a) cell[s][a] = static_cast<int>(std::floor(u(a)));
        frac[s] = u - Eigen::Vector3d(cell[s][0], cell[s][1], cell[s][2]);
        for (int a = -2; a <= 3; ++a)
          for (int b = -2; b <= 3; ++b)
            for (int c = -2; c <= 3; ++c) {
              const std::array<int, 3> q{cell[s][0] + a, cell[s][1] + b, cell[s][2] + c};
              if (index.try_emplace(key(q[0], q[1], q[2]), nodes.size()).second) nodes.push_back(q);
            }
      }
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<MapAt> at(nodes.size());
      tbb::parallel_for(std::size_t(0), nodes.size(), [&](std::size_t q) {
        thread_local MvcEvaluator::Scratch s;
        thread_local std::vector<double> w, g;
        at[q] = exact_map(mvc, delta, lo + h * Eigen::Vector3d(nodes[q][0], nodes[q][1], nodes[q][2]), s, w, g);
      });
      const double node_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      auto node = [&](int i, int j, int k) -> const MapAt& { return at[index.at(key(i, j, k))]; };
      Errors tri_all, tri_in, cub_all, cub_in;
      for (std::size_t s = 0; s < keep.size(); ++s) {
        const MapAt& e = ex[keep[s]];
        const auto [ci, cj, ck] = cell[s];
        const Eigen::Vector3d t = frac[s];
        // Trilinear.
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
        bool tri_inside = true;
        for (int c = 0; c < 8; ++c) {
          const int a = c & 1, b = (c >> 1) & 1, z = (c >> 2) & 1;
          const double wt = (a ? t(0) : 1 - t(0)) * (b ? t(1) : 1 - t(1)) * (z ? t(2) : 1 - t(2));
          const MapAt& m = node(ci + a, cj + b, ck + z);
          d += wt * m.d, J += wt * m.J;
          tri_inside = tri_inside && m.inside;
        }
        const double tp = (d - e.d).norm() / diag, tj = (J - e.J).norm() / e.J.norm();
        tri_all.add(tp, tj);
        if (tri_inside) tri_in.add(tp, tj);
        // Cubic B-spline quasi-interpolant: coefficient = the separable [−1, 8, −1]/6 filter of d.
        double w[3][4], dw[3][4];
        for (int a = 0; a < 3; ++a) cubic_bspline_weights(t(a), w[a], dw[a]);
        Eigen::Vector3d dc = Eigen::Vector3d::Zero();
        Eigen::Matrix3d Jc = Eigen::Matrix3d::Zero();
        bool cub_inside = true;
        const double f[3] = {-1.0 / 6, 8.0 / 6, -1.0 / 6};
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b)
            for (int z = 0; z < 4; ++z) {
              Eigen::Vector3d coef = Eigen::Vector3d::Zero();
              for (int p = 0; p < 3; ++p)
                for (int q = 0; q < 3; ++q)
                  for (int r = 0; r < 3; ++r) {
                    const MapAt& m = node(ci - 1 + a + p - 1, cj - 1 + b + q - 1, ck - 1 + z + r - 1);
                    coef += f[p] * f[q] * f[r] * m.d;
                    cub_inside = cub_inside && m.inside;
                  }
              dc += w[0][a] * w[1][b] * w[2][z] * coef;
              const Eigen::RowVector3d grad(dw[0][a] * w[1][b] * w[2][z], w[0][a] * dw[1][b] * w[2][z],
                                            w[0][a] * w[1][b] * dw[2][z]);
              Jc += coef * grad / h;
            }
        Jc += Eigen::Matrix3d::Identity();
        const double cp = (dc - e.d).norm() / diag, cjac = (Jc - e.J).norm() / e.J.norm();
        cub_all.add(cp, cjac);
        if (cub_inside) cub_in.add(cp, cjac);
      }
      const double basis = static_cast<double>(cage.V.rows());
      auto print = [&](const char* scheme, const char* where, const Errors& e, double bytes_per) {
        const double mib = static_cast<double>(nodes.size()) * basis * bytes_per / double(1u << 20);
        std::printf("%-9s %5d %8zu %9.1f | %-6s %9.2e %9.2e %9.2e | %9.2e %9.2e %9.2e | %6.1f%% %6.1f%%\n", scheme,
                    cells, nodes.size(), mib, where, Errors::at(e.pos, 0.5), Errors::at(e.pos, 0.99),
                    Errors::at(e.pos, 1.0), Errors::at(e.jac, 0.5), Errors::at(e.jac, 0.99), Errors::at(e.jac, 1.0),
                    100 * e.within(1e-5, 1e-4), 100 * e.within(1e-4, 1e-3));
        rows.push_back({{"scheme", scheme},
                        {"cells", cells},
                        {"nodes", nodes.size()},
                        {"node_seconds", node_s},
                        {"node_mib", mib},
                        {"where", where},
                        {"samples", e.pos.size()},
                        {"position_p50", Errors::at(e.pos, 0.5)},
                        {"position_p99", Errors::at(e.pos, 0.99)},
                        {"position_max", Errors::at(e.pos, 1.0)},
                        {"jacobian_p50", Errors::at(e.jac, 0.5)},
                        {"jacobian_p99", Errors::at(e.jac, 0.99)},
                        {"jacobian_max", Errors::at(e.jac, 1.0)},
                        {"share_within_1e-5_1e-4", e.within(1e-5, 1e-4)}});
      };
      print("trilinear", "all", tri_all, 16);
      print("trilinear", "inside", tri_in, 16);
      print("cubic", "all", cub_all, 4);
      print("cubic", "inside", cub_in, 4);
      std::printf("%-9s %5s %8s %9s | inside: %zu of %zu samples (trilinear), %zu (cubic); nodes in %.2f s\n", "", "",
                  "", "", tri_in.pos.size(), keep.size(), cub_in.pos.size(), node_s);
      std::fflush(stdout);
    }
    std::printf(
        "(node MiB: the nodes' coordinates for this cage, c_j and gradients for trilinear, c_j only for cubic;\n"
        " the last columns: share of samples with position ≤ 1e-5 (1e-4) of the diagonal and Jacobian ≤ 1e-4 "
        "(1e-3))\n");
    if (!report_path.empty()) tools::write_report(report_path, {{"scene", scene_path}, {"rows", rows}});
    return 0;
  });
}
