// transferbench: figures of the cage-based filtering family for `make bench`.
//  - Texture transfer with NCZ filtering ([ncz-transfer]) on the generated character, one thread,
//    from ~5k target triangles (the seed's 4,782-triangle head) to ~500k: each stage's median time,
//    with the cage prepared once (NczCage), and the naive baseline.
//  - Signal transfer through a cage ([cagenet]): MVC coordinates to every point, and pooling back.
#include <sd/core/coords/transfer.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/texture/character.h>
#include <sd/core/texture/ncz_transfer.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "support/cli.h"

using namespace sd;
using Clock = std::chrono::steady_clock;

namespace {
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmarks of texture transfer with NCZ filtering (one thread) and of signal transfer through a cage."};
  int repeats = 21;
  double largest = 500000;
  app.add_option("--repeats", repeats, "timed runs per size (the median is printed)")->check(CLI::Range(1, 1000));
  app.add_option("--largest", largest, "the largest target, in triangles")->check(CLI::Range(5000.0, 5e6));
  return tools::run_tool("transferbench", argc, argv, app, [&]() -> int {
    {
      const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      std::printf("texture transfer with NCZ filtering, one thread (median of %d; cage prepared once)\n", repeats);
      std::printf("%9s %8s %7s | %8s %8s %8s %8s %8s | %8s %8s | %8s\n", "triangles", "vertices", "cage F", "index",
                  "nearest", "rays", "segments", "total", "per vtx", "naive", "cage prep");
      for (int rings = 30;; rings = static_cast<int>(rings * 1.8)) {
        const int steps = std::max(6, rings / 5);
        const NczCharacter c = make_ncz_character({16, rings, steps});
        if (c.target.F.rows() > 1.3 * largest) break;
        const NczCage cage(c.cage);
        std::vector<double> idx, nearest, rays, seg, total, naive;
        const int n = c.target.F.rows() > 100000 ? std::max(1, repeats / 7) : repeats;
        for (int i = 0; i < n; ++i) {
          const NczResult r = cage.transfer(c.target);
          idx.push_back(r.seconds.index), nearest.push_back(r.seconds.nearest), rays.push_back(r.seconds.rays);
          seg.push_back(r.seconds.segments), total.push_back(r.seconds.total);
          const auto t0 = Clock::now();
          const Eigen::MatrixX2d uv = cage.naive(c.target);
          naive.push_back(since(t0));
        }
        const double t = median(total);
        std::printf("%9lld %8lld %7lld | %6.2fms %6.2fms %6.2fms %6.2fms %6.2fms | %6.2fus %6.2fms | %6.2fms\n",
                    static_cast<long long>(c.target.F.rows()), static_cast<long long>(c.target.V.rows()),
                    static_cast<long long>(c.cage.mesh.F.rows()), 1e3 * median(idx), 1e3 * median(nearest),
                    1e3 * median(rays), 1e3 * median(seg), 1e3 * t, 1e6 * t / c.target.V.rows(), 1e3 * median(naive),
                    1e3 * cage.seconds());
        std::fflush(stdout);
      }
    }
    std::printf("\nsignal transfer through a cage (MVC, all threads)\n");
    std::printf("%8s %8s | %10s %12s | %10s\n", "cage V", "points", "transfer", "points/s", "pool");
    for (const int points : {10000, 100000}) {
      const Mesh cage = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 1.0; },
                                      Eigen::Vector3d::Constant(-1.3), Eigen::Vector3d::Constant(1.3), 0.3);
      Eigen::MatrixX3d P = Eigen::MatrixX3d::Random(points, 3) * 0.55;
      const Eigen::MatrixXd s = cage.V.col(0) * 2 - cage.V.col(1);
      auto t0 = Clock::now();
      const Eigen::MatrixXd out = transfer_to_points(cage, s, P);
      const double tt = since(t0);
      t0 = Clock::now();
      const Eigen::MatrixXd back = pool_to_cage(cage, P, out, 0.01);
      const double tp = since(t0);
      std::printf("%8lld %8d | %8.3f s %10.3g | %8.3f s\n", static_cast<long long>(cage.V.rows()), points, tt,
                  points / tt, tp);
      std::fflush(stdout);
    }
    return 0;
  });
}
