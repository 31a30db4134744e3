// splatbench: rasterizer and PLY-load benchmark (`make bench`). Prints ms per frame and
// Gaussian–pixel rates for 1 and 2 threads on bulba.ply (800×800, from ../shared/data when
// present) and on a procedural 1M-Gaussian SH-3 scene at 1920×1080, plus PLY load throughput.
#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/splat/camera.h>
#include <sd/splat/deform.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>
#include <sd/splat/silhouette.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "support/cli.h"

namespace fs = std::filesystem;
using namespace sd;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A dense cloud filling the view of a camera at the origin looking down +z: many overlapping,
// semi-transparent, randomly oriented Gaussians with random SH-3 colour.
Gaussians procedural_scene(long n, std::uint64_t seed) {
  Gaussians g;
  g.resize(n, 3);
  Rng rng(seed);
  for (long i = 0; i < n; ++i) {
    const double z = rng.uniform(4.0, 12.0);
    g.means.row(i) << static_cast<float>(rng.uniform(-1.0, 1.0) * z),
        static_cast<float>(rng.uniform(-0.5625, 0.5625) * z), static_cast<float>(z);
    Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    q.normalize();
    g.rotations.row(i) << static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
        static_cast<float>(q.z());
    for (int a = 0; a < 3; ++a) g.log_scales(i, a) = static_cast<float>(std::log(0.0085) + 0.5 * rng.normal());
    g.opacity_logits(i) = static_cast<float>(rng.uniform(-2.0, 0.5));
    for (int k = 0; k < g.sh.cols(); ++k) g.sh(i, k) = static_cast<float>((k < 3 ? 1.0 : 0.25) * rng.normal());
  }
  return g;
}

struct Timing {
  double ms;
  RenderResult r;
};

SimdLevel g_simd = SimdLevel::Auto;

Timing time_render(const Gaussians& g, const Camera& cam, int threads, int repeats) {
  RasterOptions o;
  o.threads = threads;
  o.simd = g_simd;
  std::vector<double> t;
  Rasterizer rast;
  RenderResult r;
  rast.render(g, cam, o, r);  // warm-up: first frame allocates the buffers
  for (int k = 0; k < repeats; ++k) {
    const auto t0 = Clock::now();
    rast.render(g, cam, o, r);
    t.push_back(seconds_since(t0) * 1000.0);
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], std::move(r)};
}

void report(const char* name, const Gaussians& g, const Camera& cam, int repeats) {
  for (int threads : {1, 2}) {
    const Timing tm = time_render(g, cam, threads, repeats);
    const RenderStats& s = tm.r.stats;
    std::printf(
        "%-12s %4dx%-4d threads=%d  %8.1f ms/frame  (pre %.1f, sort %.1f, raster %.1f)  "
        "blended %.0f M/s  evaluated %.0f M/s\n",
        name, cam.width, cam.height, threads, tm.ms, s.preprocess_ms, s.sort_ms, s.raster_ms, s.blended / tm.ms / 1e3,
        s.evaluated / tm.ms / 1e3);
    if (threads == 1)
      std::printf(
          "%-12s Gaussians %ld, visible %zu, tile entries %zu, covered pixels %.1f%%, "
          "blended per covered pixel %.1f\n",
          name, static_cast<long>(g.size()), s.visible, s.tile_entries,
          100.0 * s.covered_pixels / (static_cast<double>(cam.width) * cam.height),
          s.covered_pixels ? static_cast<double>(s.blended) / s.covered_pixels : 0.0);
  }
}

// The silhouette's backward pass against its forward (alpha only) and render()'s, 2 threads.
void report_silhouette(const char* name, const Gaussians& g, const Camera& cam, int repeats) {
  RasterOptions o;
  o.threads = 2;
  o.simd = g_simd;
  SilhouetteRasterizer sr;
  std::vector<float> alpha, dl(static_cast<std::size_t>(cam.width) * cam.height, 1.0f);
  SilhouetteGradients grads;
  auto best = [&](auto&& f) {
    f();  // warm-up
    double b = 1e300;
    for (int k = 0; k < repeats; ++k) {
      const auto t0 = Clock::now();
      f();
      b = std::min(b, seconds_since(t0) * 1000.0);
    }
    return b;
  };
  const double render_ms = time_render(g, cam, 2, repeats).ms;
  const double fwd = best([&] { sr.alpha(g, cam, o, alpha); });
  const double bwd = best([&] { sr.backward(g, cam, o, dl, grads, &alpha); });
  std::printf(
      "%-12s %4dx%-4d silhouette (2 threads): render %.1f ms, alpha %.1f ms, backward (with its forward) %.1f ms = "
      "%.2fx render\n",
      name, cam.width, cam.height, render_ms, fwd, bwd, bwd / render_ms);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the rasterizer and PLY loading."};
  std::string bulba = "../shared/data/splats/bulba.ply";
  long big = 1000000;
  int repeats = 5;
  app.add_option("--bulba", bulba, "path of bulba.ply");
  app.add_option("--gaussians", big, "size of the procedural scene")->check(CLI::Range(1L, 20000000L));
  app.add_option("--repeats", repeats, "timed renders per case (median printed)")->check(CLI::Range(1, 100));
  std::string simd = "auto";
  app.add_option("--simd", simd, "tile kernel: auto, sse2, avx2, avx512")
      ->check(CLI::IsMember({"auto", "sse2", "avx2", "avx512"}));
  return tools::run_tool("splatbench", argc, argv, app, [&]() -> int {
    g_simd = simd == "sse2"     ? SimdLevel::Sse2
             : simd == "avx2"   ? SimdLevel::Avx2
             : simd == "avx512" ? SimdLevel::Avx512
                                : SimdLevel::Auto;
    if (!simd_supported(g_simd)) throw InvalidInput("--simd " + simd + ": not supported by this CPU");
    const char* chosen = g_simd != SimdLevel::Auto           ? simd.c_str()
                         : simd_supported(SimdLevel::Avx512) ? "avx512 (auto)"
                         : simd_supported(SimdLevel::Avx2)   ? "avx2 (auto)"
                                                             : "sse2 (auto)";
    std::printf("splatbench: %u hardware threads, tile kernel %s\n", std::thread::hardware_concurrency(), chosen);
    if (fs::exists(bulba)) {
      const Gaussians g = read_gaussians(bulba);
      OrbitOptions oo;
      oo.count = 1;
      oo.width = oo.height = 800;
      oo.margin = 1.0;
      report("bulba", g, orbit_cameras(g.means, oo)[0], repeats);
      report_silhouette("bulba", g, orbit_cameras(g.means, oo)[0], repeats);
      oo.width = oo.height = 128;
      report_silhouette("bulba", g, orbit_cameras(g.means, oo)[0], repeats);
    } else {
      std::printf("bulba        skipped (%s not found)\n", bulba.c_str());
    }

    const auto t0 = Clock::now();
    const Gaussians g = procedural_scene(big, 42);
    std::printf("procedural   generated %ld Gaussians in %.2f s\n", big, seconds_since(t0));
    Camera cam;
    cam.width = 1920;
    cam.height = 1080;
    cam.fx = cam.fy = 1920.0 / 2.0;
    cam.cx = 960;
    cam.cy = 540;
    report("procedural", g, cam, repeats);
    report_silhouette("procedural", g, cam, repeats);

    // PLY load throughput (from the page cache: the file was just written).
    const fs::path tmp = fs::temp_directory_path() / "splatbench_load.ply";
    write_gaussians(tmp, g);
    const double mb = fs::file_size(tmp) / 1e6;
    double best = 1e30;
    for (int k = 0; k < 3; ++k) {
      const auto t1 = Clock::now();
      const Gaussians back = read_gaussians(tmp);
      best = std::min(best, seconds_since(t1));
      if (back.size() != g.size()) throw Error("load benchmark: wrong count read back");
    }
    fs::remove(tmp);
    std::printf("ply load     %.0f MB in %.3f s = %.0f MB/s\n", mb, best, mb / best);

    // The interchange formats: write (the loss measured by reading back is timed apart) and read.
    for (const char* ext : {".compressed.ply", ".spz"}) {
      const fs::path f = fs::temp_directory_path() / (std::string("splatbench_format") + ext);
      WriteOptions wo;
      wo.measure_loss = false;
      const auto tw = Clock::now();
      write_gaussians(f, g, wo);
      const double write_s = seconds_since(tw);
      double read_s = 1e30;
      for (int k = 0; k < 2; ++k) {
        const auto tr = Clock::now();
        const Gaussians back = read_gaussians(f);
        read_s = std::min(read_s, seconds_since(tr));
        if (back.size() != g.size()) throw Error("format benchmark: wrong count read back");
      }
      const WriteSummary loss = write_gaussians(f, g);
      std::printf(
          "%-15s %.1f MB (%.1f%% of the PLY): write %.2f s, read %.2f s; largest error position %.2g (%.2g of the "
          "scene), "
          "rotation %.2f deg\n",
          ext + 1, fs::file_size(f) / 1e6, 100.0 * fs::file_size(f) / 1e6 / mb, write_s, read_s, loss.position,
          loss.position_relative, loss.rotation_deg);
      fs::remove(f);
    }

    // A 15×15×15 control lattice (3,375 nodes) over the scene, every node moved.
    const Lattice lattice = robust_lattice(g, Eigen::Vector3i(15, 15, 15));
    Eigen::MatrixX3d nodes = lattice.rest_nodes();
    for (Eigen::Index i = 0; i < nodes.rows(); ++i)
      nodes.row(i) +=
          0.02 * (lattice.hi - lattice.lo)
                     .transpose()
                     .cwiseProduct(Eigen::RowVector3d(std::sin(1.0 * i), std::cos(1.3 * i), std::sin(0.7 * i)));
    for (LatticeBasis basis : {LatticeBasis::Trilinear, LatticeBasis::Bernstein}) {
      Gaussians moved = g;
      const DeformStats st = deform_gaussians_lattice(moved, lattice, nodes, basis);
      std::printf(
          "lattice      15x15x15 %-9s on %ld Gaussians (%zu inside): %.2f s = %.2f M Gaussians/s, det J in [%.3f, "
          "%.3f]\n",
          basis == LatticeBasis::Trilinear ? "trilinear" : "bernstein", big, st.inside, st.seconds,
          st.inside / st.seconds / 1e6, st.det_min, st.det_max);
    }
    return 0;
  });
}
