// deformbench: figures of the main job for `make bench`. Per scene and cage size: cage building
// (not part of the targets), binding throughput (Gaussian·face pairs per second, Jacobians
// included), applying a binding (deform), re-deforming for a second target from the binding held
// in memory and from a binding cache file, and peak memory.
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/image/metrics.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/deform.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/splat_cage.h>
#include <sd/splat/transport.h>
#include <sys/resource.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "bench_cages.h"
#include "support/cli.h"
#include "support/paths.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

namespace {
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
double peak_gib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / (1024.0 * 1024.0);  // ru_maxrss is in KiB on Linux
}

// The per-Gaussian cost of moving a Gaussian by its local affine map (transport.h), one thread:
// transport_batch (the transport loop's way), transport_gaussian one at a time, and the parts (Σ' = J Σ Jᵀ re-factored,
// the polar rotation of J, the SH band matrices and their application), for SH degrees 0, 1 and 3, on random Gaussians
// and smooth random Jacobians (rotations up to 30°, stretches up to 20 %).
void transport_costs(nlohmann::json& report) {
  constexpr Eigen::Index n = 100000;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Matrix3d> js(static_cast<std::size_t>(n));
  for (auto& J : js) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    J = Eigen::AngleAxisd(0.5 * u(rng), axis).toRotationMatrix() *
        Eigen::Vector3d(1 + 0.2 * u(rng), 1 + 0.2 * u(rng), 1 + 0.2 * u(rng)).asDiagonal();
  }
  std::printf("\ntransport, one thread, ns per Gaussian:  %8s %8s %8s %8s %8s\n", "batched", "single", "polar",
              "SH mats", "SH apply");
  nlohmann::json rows = nlohmann::json::array();
  for (int degree : {0, 1, 3}) {
    Gaussians g;
    g.resize(n, degree);
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Quaterniond q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
      g.rotations.row(i) << float(q.w()), float(q.x()), float(q.y()), float(q.z());
      for (int a = 0; a < 3; ++a) g.log_scales(i, a) = static_cast<float>(-4 + 2 * u(rng));
      for (Eigen::Index k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>(0.3 * u(rng));
    }
    auto per = [&](auto&& body) {
      const auto t = Clock::now();
      for (Eigen::Index i = 0; i < n; ++i) body(i);
      return 1e9 * since(t) / static_cast<double>(n);
    };
    double sink = 0;
    const double whole = per(
        [&](Eigen::Index i) { transport_gaussian(g, i, Eigen::Vector3d::Zero(), js[static_cast<std::size_t>(i)]); });
    std::vector<Eigen::Index> idx(static_cast<std::size_t>(n));
    std::vector<Eigen::Vector3d> mus(static_cast<std::size_t>(n), Eigen::Vector3d::Zero());
    for (Eigen::Index i = 0; i < n; ++i) idx[static_cast<std::size_t>(i)] = i;
    const auto tb = Clock::now();
    for (std::size_t i = 0; i < static_cast<std::size_t>(n); i += 32)
      transport_batch(g, idx.data() + i, std::min<std::size_t>(32, static_cast<std::size_t>(n) - i), mus.data() + i,
                      js.data() + i);
    const double batch = 1e9 * since(tb) / static_cast<double>(n);
    const double polar = per([&](Eigen::Index i) { sink += polar_rotation(js[static_cast<std::size_t>(i)])(0, 0); });
    std::vector<ShRotation> mats(degree > 0 ? static_cast<std::size_t>(n) : 0);
    const double sh_mats = degree == 0 ? 0.0 : per([&](Eigen::Index i) {
      mats[static_cast<std::size_t>(i)] = sh_rotation(js[static_cast<std::size_t>(i)], degree);
    });
    const double sh_apply =
        degree == 0 ? 0.0
                    : per([&](Eigen::Index i) { rotate_sh(&g.sh(i, 0), degree, mats[static_cast<std::size_t>(i)]); });
    std::printf("  SH degree %d %29s %8.0f %8.0f %8.0f %8.0f %8.0f%s\n", degree, "", batch, whole, polar, sh_mats,
                sh_apply, sink == 12345.678 ? " " : "");
    rows.push_back({{"sh_degree", degree},
                    {"batched_ns", batch},
                    {"single_ns", whole},
                    {"polar_ns", polar},
                    {"sh_matrices_ns", sh_mats},
                    {"sh_apply_ns", sh_apply}});
  }
  report["transport"] = rows;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark binding and deforming 3DGS scenes through cages (the main job)."};
  std::vector<std::string> cases = {"../shared/data/splats/bulba.ply:300"};
  std::string report_path, cache_dir = fs::temp_directory_path().string();
  double memory_gib = 12;
  app.add_option("--case", cases, "SCENE:CAGE_VERTICES, repeatable");
  app.add_option("--memory-limit", memory_gib, "GiB a binding may hold (a larger one is chunked)");
  app.add_option("--cache-dir", cache_dir, "where the binding cache files go (removed afterwards)");
  app.add_option("--report", report_path, "write a JSON report here");
  return tools::run_tool("deformbench", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    for (const auto& spec : cases) paths.read("--case scene", spec.substr(0, spec.rfind(':')));
    paths.write("--report", report_path);
    paths.check();
    nlohmann::json rows = nlohmann::json::array();
    std::printf("%-22s %9s %5s %5s | %7s | %8s %10s | %8s %9s %9s | %8s %8s\n", "scene", "gaussians", "V", "F",
                "cage s", "bind s", "pairs/s", "deform s", "redeform", "from file", "bind GiB", "peak GiB");
    std::printf(
        "(deform, redeform: from the binding in memory; from file: a fresh deform reading the cache file;\n"
        " peak: resident memory while the whole binding is held)\n");
    for (const auto& spec : cases) {
      const auto colon = spec.rfind(':');
      if (colon == std::string::npos) throw InvalidInput("--case '" + spec + "': expected SCENE:CAGE_VERTICES");
      const fs::path path = spec.substr(0, colon);
      const int vertices = std::stoi(spec.substr(colon + 1));
      if (!fs::exists(path)) {
        std::printf("%-22s skipped (not found)\n", path.filename().string().c_str());
        continue;
      }
      const Gaussians scene = read_gaussians(path);
      auto t = Clock::now();
      SplatCageOptions co;
      co.cage.simplify.target_vertices = vertices;
      const Mesh cage = build_splat_cage(scene, co).cage;
      const double cage_s = since(t);
      const Mesh target = bench::bent(cage, 30), target2 = bench::bent(cage, -20);
      const std::size_t n = static_cast<std::size_t>(scene.size()), nf = static_cast<std::size_t>(cage.F.rows());

      // Binding held in memory: bind once, deform for two targets; then save it as a cache file.
      const fs::path cache = fs::path(cache_dir) / ("deformbench_" + std::to_string(::getpid()) + ".bind");
      fs::remove(cache);
      double bind_s = 0, deform_s = 0, redeform_s = 0, binding_gib = 0, peak_bound = 0;
      DeformStats st;
      {
        CageDeformerOptions co;
        co.memory_limit = std::size_t(1) << 62;  // held whole: the in-memory figures
        CageDeformer d(cage, co);
        t = Clock::now();
        d.bind(scene);
        bind_s = since(t);
        Gaussians g = scene;
        t = Clock::now();
        st = d.deform(target, g);
        deform_s = since(t);
        g = scene;
        t = Clock::now();
        d.deform(target2, g);
        redeform_s = since(t);
        binding_gib = static_cast<double>(d.bind_stats().bytes) / (1u << 30);
        peak_bound = peak_gib();
        d.save(cache);
      }
      // A fresh deform through the cache file (mapped chunk by chunk within the memory limit).
      Gaussians g = scene;
      DeformOptions o;
      o.bind_cache = cache;
      o.memory_limit = static_cast<std::size_t>(memory_gib * double(1u << 30));
      t = Clock::now();
      deform_gaussians(g, cage, target2, o);
      const double file_s = since(t);
      fs::remove(cache);
      const double pairs = static_cast<double>(n) * static_cast<double>(nf) / bind_s;
      std::printf("%-22s %9zu %5lld %5zu | %7.1f | %8.2f %10.3g | %8.2f %9.2f %9.2f | %8.2f %8.2f\n",
                  path.filename().string().c_str(), n, static_cast<long long>(cage.V.rows()), nf, cage_s, bind_s, pairs,
                  deform_s, redeform_s, file_s, binding_gib, peak_bound);
      std::fflush(stdout);
      // The grid binding (BindingKind::Grid, its default resolution) beside it: bind, deform, re-deform, size,
      // and how far its second target's centres lie from the exact ones (of the cage diagonal).
      double grid_bind_s = 0, grid_deform_s = 0, grid_redeform_s = 0, grid_gib = 0, grid_err = 0, grid_share = 0;
      double grid_into_s = 0, grid_drag_s = 0, grid_file_s = 0, grid_psnr = 1e9;
      std::size_t drag_rows = 0;
      {
        CageDeformerOptions go;
        go.binding = BindingKind::Grid;
        CageDeformer d(cage, go);
        t = Clock::now();
        const BindStats& bs = d.bind(scene);
        grid_bind_s = since(t);
        grid_gib = static_cast<double>(bs.bytes) / (1u << 30);
        grid_share = static_cast<double>(bs.grid_stats.points_interpolated) / static_cast<double>(n);
        Gaussians gg = scene;
        t = Clock::now();
        d.deform(target, gg);
        grid_deform_s = since(t);
        gg = scene;
        t = Clock::now();
        d.deform(target2, gg);
        grid_redeform_s = since(t);
        const double diag = (cage.V.colwise().maxCoeff() - cage.V.colwise().minCoeff()).norm();
        for (Eigen::Index i = 0; i < gg.size(); ++i)
          grid_err = std::max(grid_err, static_cast<double>((gg.means.row(i) - g.means.row(i)).norm()) / diag);
        // The renders of the two deformed scenes (grid against exact) from 4 orbit views, 512²: the worst PSNR.
        {
          OrbitOptions oo;
          oo.count = 4;
          oo.width = oo.height = 512;
          Rasterizer rasterizer;
          RenderResult a, b;
          for (const Camera& cam : orbit_cameras(scene.means, oo)) {
            rasterizer.render(g, cam, RasterOptions{}, a);
            rasterizer.render(gg, cam, RasterOptions{}, b);
            grid_psnr = std::min(grid_psnr, psnr(b.rgb_image(), a.rgb_image()));
          }
        }
        // A live editor's loop: the rest scene deformed into a scene kept between calls, for a new
        // target (every vertex moved), then drags of 10 vertices spread over the cage (0.2 % of the
        // diagonal each).
        // (Each the median of several calls: one call is at the mercy of the machine's other work.)
        auto median = [](std::vector<double> v) {
          std::sort(v.begin(), v.end());
          return v[v.size() / 2];
        };
        Gaussians out = scene;
        d.deform(target, scene, out);
        std::vector<double> into;
        for (int k = 0; k < 3; ++k) {
          t = Clock::now();
          d.deform(k % 2 ? target : target2, scene, out);
          into.push_back(since(t));
        }
        grid_into_s = median(into);
        d.deform(target2, scene, out);
        Mesh now = target2;
        constexpr int kDrags = 9, kMoved = 10;
        std::vector<double> drags;
        for (int drag = 0; drag < kDrags; ++drag) {
          std::vector<int> moved;
          Eigen::MatrixX3d to(kMoved, 3);
          for (int k = 0; k < kMoved; ++k) {
            moved.push_back(static_cast<int>((k * now.V.rows()) / kMoved));
            to.row(k) = now.V.row(moved.back()) + 0.002 * diag * Eigen::RowVector3d(1, drag % 2 ? -1 : 1, 0.5);
          }
          t = Clock::now();
          drag_rows = d.update(moved, to, scene, out).rows_changed;
          drags.push_back(since(t));
        }
        grid_drag_s = median(drags);
        d.save(cache);
      }
      {
        // A fresh deformer reading the grid's cache file, then one deform (the binding part of a
        // fresh process's run; splatdeform adds reading and writing the scene).
        CageDeformerOptions go;
        go.binding = BindingKind::Grid;
        go.bind_cache = cache;
        t = Clock::now();
        CageDeformer d(cage, go);
        d.bind(scene);
        Gaussians gg = scene;
        d.deform(target2, gg);
        grid_file_s = since(t);
        fs::remove(cache);
      }
      std::printf(
          "%-22s %9s %5s %5s | %7s | %8.2f %10s | %8.2f %9.2f %9.2f | %8.2f %8.2f  (grid: %.1f %% interpolated, "
          "centres within %.2g of the exact)\n",
          "  grid binding", "", "", "", "", grid_bind_s, "", grid_deform_s, grid_redeform_s, grid_file_s, grid_gib,
          peak_gib(), 100 * grid_share, grid_err);
      std::printf(
          "%-22s re-deform into a kept scene %.3f s, a drag of 10 vertices %.3f s (%zu basis rows); renders vs "
          "exact: worst %.1f dB\n",
          "", grid_into_s, grid_drag_s, drag_rows, grid_psnr);
      std::fflush(stdout);
      rows.push_back({{"scene", path.string()},
                      {"grid_bind_seconds", grid_bind_s},
                      {"grid_deform_seconds", grid_deform_s},
                      {"grid_redeform_seconds", grid_redeform_s},
                      {"grid_redeform_into_seconds", grid_into_s},
                      {"grid_drag_seconds", grid_drag_s},
                      {"grid_redeform_from_cache_seconds", grid_file_s},
                      {"grid_render_psnr_vs_exact", grid_psnr},
                      {"grid_drag_basis_rows", drag_rows},
                      {"grid_binding_gib", grid_gib},
                      {"grid_interpolated_share", grid_share},
                      {"grid_max_centre_error", grid_err},
                      {"gaussians", n},
                      {"cage_vertices", cage.V.rows()},
                      {"cage_faces", nf},
                      {"cage_seconds", cage_s},
                      {"bind_seconds", bind_s},
                      {"pairs_per_second", pairs},
                      {"deform_seconds", deform_s},
                      {"redeform_seconds", redeform_s},
                      {"redeform_from_cache_seconds", file_s},
                      {"binding_gib", binding_gib},
                      {"inverted", st.inverted},
                      {"peak_rss_gib_with_binding", peak_bound}});
    }
    nlohmann::json report = {{"cases", rows}};
    transport_costs(report);
    if (!report_path.empty()) tools::write_report(report_path, report);
    return 0;
  });
}
