// meshdist: Metro-like distances between two meshes ([metrics]).
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/distances.h>
#include <sd/core/mesh/io.h>

#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"

using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{"Symmetric Hausdorff, mean and RMS surface distance between two meshes (by dense sampling)."};
  std::string a, b, report_path;
  std::size_t samples = 200000;
  bool quiet = false;
  app.add_option("a", a, "reference mesh (distances are also given relative to its bounding-box diagonal)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("b", b, "other mesh")->required()->check(CLI::ExistingFile);
  app.add_option("--samples", samples, "surface samples per mesh (plus all vertices)")
      ->check(CLI::Range(std::size_t(1), std::size_t(100000000)));
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "print nothing (use with --report)");
  return tools::run_tool("meshdist", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    paths.read("first mesh", a);
    paths.read("second mesh", b);
    paths.write("--report", report_path);
    paths.check();
    const Mesh ma = tools::doing("reading " + a, [&] { return read_mesh(a); }),
               mb = tools::doing("reading " + b, [&] { return read_mesh(b); });
    if (ma.F.rows() == 0) throw InvalidInput(a + ": no faces");
    if (mb.F.rows() == 0) throw InvalidInput(b + ": no faces");
    const SurfaceDistances d = surface_distances(ma, mb, samples);
    const double va = mesh_volume(ma), vb = mesh_volume(mb);
    if (!quiet) {
      std::printf("                 absolute       relative to diagonal %.6g\n", d.diagonal);
      std::printf("hausdorff   %14.6g  %14.6g\n", d.hausdorff(), d.hausdorff() / d.diagonal);
      std::printf("mean        %14.6g  %14.6g\n", d.mean(), d.mean() / d.diagonal);
      std::printf("rms         %14.6g  %14.6g\n", d.rms(), d.rms() / d.diagonal);
      std::printf("a->b max/mean/rms  %g / %g / %g\n", d.max_ab, d.mean_ab, d.rms_ab);
      std::printf("b->a max/mean/rms  %g / %g / %g\n", d.max_ba, d.mean_ba, d.rms_ba);
      std::printf("volume ratio b/a   %g\n", va != 0 ? vb / va : 0.0);
    }
    if (!report_path.empty())
      tools::write_report(report_path, {{"a", a},
                                        {"b", b},
                                        {"diagonal", d.diagonal},
                                        {"hausdorff", d.hausdorff()},
                                        {"mean", d.mean()},
                                        {"rms", d.rms()},
                                        {"hausdorff_relative", d.hausdorff() / d.diagonal},
                                        {"mean_relative", d.mean() / d.diagonal},
                                        {"rms_relative", d.rms() / d.diagonal},
                                        {"a_to_b", {{"max", d.max_ab}, {"mean", d.mean_ab}, {"rms", d.rms_ab}}},
                                        {"b_to_a", {{"max", d.max_ba}, {"mean", d.mean_ba}, {"rms", d.rms_ba}}},
                                        {"volume_a", va},
                                        {"volume_b", vb},
                                        {"volume_ratio", va != 0 ? vb / va : 0.0}});
    return 0;
  });
}
