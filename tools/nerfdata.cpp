// nerfdata: render a 3DGS scene into a NeRF-synthetic dataset (RGBA PNGs and
// transforms_{train,val,test}.json) from cameras on a sphere around it.
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/json.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "support/cli.h"
#include "support/paths.h"
#include "support/progress.h"

namespace fs = std::filesystem;
using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{
      "Render a 3DGS scene into a NeRF-synthetic dataset: DIR/{train,val,test}/r_<i>.png (RGBA) and "
      "transforms_*.json."};
  std::string scene, out, up = "y", recipe, place, distances;
  bool no_box = false;
  int train = 100, val = 10, test = 20, size = 128;
  double fov = 40, min_elevation = -10, margin = 1.25;
  bool quiet = false;
  app.add_option("scene", scene, "3DGS scene (.ply, compressed .ply, .spz, .sog or meta.json, .splat)");
  app.add_option("-o,--out", out, "dataset folder");
  app.add_option("--recipe", recipe,
                 "JSON recipe (keys scene, out, train, val, test, size, fov, min_elevation, up); flags override it")
      ->check(CLI::ExistingFile);
  app.add_option("--train", train, "training views")->check(CLI::Range(1, 100000));
  app.add_option("--val", val, "validation views")->check(CLI::Range(0, 100000));
  app.add_option("--test", test, "test views")->check(CLI::Range(0, 100000));
  app.add_option("--size", size, "image width and height")->check(CLI::Range(8, 4096));
  app.add_option("--fov", fov, "horizontal field of view in degrees")->check(CLI::Range(5.0, 120.0));
  app.add_option("--min-elevation", min_elevation,
                 "lowest camera elevation in degrees (views cover elevations above it)")
      ->check(CLI::Range(-89.0, 89.0));
  app.add_option("--up", up, "world up axis: x, y, z, -x, -y, -z");
  app.add_option("--margin", margin, "scene box = robust bounds of the means grown by this factor")
      ->check(CLI::Range(1.0, 10.0));
  app.add_option("--place", place,
                 "move and scale the scene (uniformly) so its robust bounds fit this box, centred: x0,y0,z0,x1,y1,z1 "
                 "(for datasets off the origin at another scale)");
  app.add_option(
      "--distances", distances,
      "camera distances from the scene centre spread over min,max (default: one distance that frames the scene)");
  app.add_flag("--no-box", no_box,
               "do not write the scene box (sd_box) into the transforms files, as a user's dataset would not have it");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("nerfdata", argc, argv, app, [&]() -> int {
    if (!recipe.empty()) {
      const nlohmann::json j = read_json_file(recipe);
      if (!j.is_object()) throw InvalidInput(recipe + ": not a JSON object");
      try {
        auto take = [&](const char* key, const char* flag, auto& v) {
          if (j.contains(key) && app.count(flag) == 0) v = j[key].get<std::decay_t<decltype(v)>>();
        };
        take("scene", "scene", scene), take("out", "--out", out), take("train", "--train", train),
            take("val", "--val", val);
        take("test", "--test", test), take("size", "--size", size), take("fov", "--fov", fov);
        take("min_elevation", "--min-elevation", min_elevation), take("up", "--up", up);
      } catch (const nlohmann::json::exception& e) {
        throw InvalidInput(recipe + ": " + json_message(e));
      }
    }
    if (scene.empty() || out.empty()) throw InvalidInput("give the scene and -o DIR (or a --recipe with them)");
    if (!fs::exists(scene)) throw InvalidInput(scene + ": no such file");
    // Never write over a folder that holds something (it could be the user's own dataset).
    if (fs::exists(out) && (!fs::is_directory(out) || !fs::is_empty(out)))
      throw InvalidInput(out + ": exists and is not an empty folder; choose a new output folder");
    {
      tools::PathPlan plan;
      plan.read("scene", scene);
      plan.read("--recipe", recipe);
      for (const char* split : {"train", "val", "test"})
        plan.write("-o", fs::path(out) / ("transforms_" + std::string(split) + ".json"));
      plan.check();
    }
    Gaussians g = tools::doing("reading " + scene, [&] { return read_gaussians(scene); });
    if (g.size() == 0) throw InvalidInput(scene + ": no Gaussians to render");
    auto robust_box = [&](Eigen::Vector3d& lo, Eigen::Vector3d& hi) {  // 2 % / 98 % quantiles of the means per axis
      for (int a = 0; a < 3; ++a) {
        std::vector<float> v(static_cast<std::size_t>(g.size()));
        for (Eigen::Index i = 0; i < g.size(); ++i) v[static_cast<std::size_t>(i)] = g.means(i, a);
        std::sort(v.begin(), v.end());
        lo(a) = v[static_cast<std::size_t>(0.02 * (v.size() - 1))],
        hi(a) = v[static_cast<std::size_t>(0.98 * (v.size() - 1))];
      }
    };
    if (!place.empty()) {
      const std::array<double, 6> p = tools::parse_box(place, "--place");
      Eigen::Vector3d lo, hi;
      robust_box(lo, hi);
      const Eigen::Vector3d target_lo(p[0], p[1], p[2]), target_hi(p[3], p[4], p[5]);
      const Eigen::Vector3d ext = (hi - lo).cwiseMax(1e-9 * (hi - lo).norm() + 1e-30);
      const double s = (target_hi - target_lo).cwiseQuotient(ext).minCoeff();
      const Eigen::Vector3d from = 0.5 * (lo + hi), to = 0.5 * (target_lo + target_hi);
      for (Eigen::Index i = 0; i < g.size(); ++i) {
        const Eigen::Vector3d m = g.means.row(i).cast<double>().transpose();
        g.means.row(i) = ((m - from) * s + to).cast<float>().transpose();
      }
      g.log_scales.array() += static_cast<float>(std::log(s));
    }
    double dmin = 0, dmax = 0;
    if (!distances.empty()) {
      const std::vector<double> d = tools::parse_numbers(distances, "--distances");
      if (d.size() != 2 || !(d[0] > 0 && d[1] >= d[0]))
        throw InvalidInput("--distances must be min,max with 0 < min <= max, not '" + distances + "'");
      dmin = d[0], dmax = d[1];
    }
    // Framing from an orbit (robust centre and a distance at which the scene fits the view).
    OrbitOptions oo;
    oo.count = 1, oo.width = size, oo.height = size, oo.fov_x_deg = fov, oo.up = tools::parse_axis(up);
    const Camera ref = orbit_cameras(g.means, oo)[0];
    // The robust box of the means (2 % quantiles per axis), grown by --margin, as the scene box.
    Eigen::Vector3d lo, hi;
    robust_box(lo, hi);
    const Eigen::Vector3d centre = 0.5 * (lo + hi), half = 0.5 * margin * (hi - lo).cwiseMax(1e-6 * (hi - lo).norm());
    const double dist = (ref.centre() - centre).norm();
    const Eigen::Vector3d upv = oo.up;
    // A Fibonacci spiral over the part of the sphere above min_elevation; splits interleaved so
    // each covers the whole range.
    const int total = train + val + test;
    const double zmin = std::sin(min_elevation * M_PI / 180);
    Eigen::Vector3d e1 = upv.unitOrthogonal(), e2 = upv.cross(e1);
    std::vector<Camera> cams;
    for (int i = 0; i < total; ++i) {
      const double z = 1 - (1 - zmin) * (i + 0.5) / total, r = std::sqrt(std::max(0.0, 1 - z * z)),
                   phi = i * 2.399963229728653;
      const Eigen::Vector3d dir = z * upv + r * (std::cos(phi) * e1 + std::sin(phi) * e2);
      Camera c = ref;
      // --distances: spread over [min, max] in a low-discrepancy order (golden ratio).
      const double di = dmax > 0 ? dmin + (dmax - dmin) * std::fmod((i + 0.5) * 0.6180339887498949, 1.0) : dist;
      c.set_pose(centre + di * dir, look_at(centre + di * dir, centre, upv));
      cams.push_back(c);
    }
    const std::array<float, 6> box{
        static_cast<float>(centre.x() - half.x()), static_cast<float>(centre.y() - half.y()),
        static_cast<float>(centre.z() - half.z()), static_cast<float>(centre.x() + half.x()),
        static_cast<float>(centre.y() + half.y()), static_cast<float>(centre.z() + half.z())};
    Rasterizer rasterizer;
    RenderResult r;
    RasterOptions ro;  // black background: the colour is un-premultiplied by alpha below
    tools::Progress bar("render", static_cast<std::size_t>(total), quiet, "views");
    const char* names[3] = {"train", "val", "test"};
    std::vector<Camera> split[3];
    std::vector<std::string> paths[3];
    for (int i = 0; i < total; ++i) {
      const int s = (i % 10 == 9 && test > 0 && static_cast<int>(split[2].size()) < test) ? 2
                    : (i % 10 == 4 && val > 0 && static_cast<int>(split[1].size()) < val) ? 1
                    : static_cast<int>(split[0].size()) < train                           ? 0
                    : static_cast<int>(split[2].size()) < test                            ? 2
                                                                                          : 1;
      Camera c = cams[static_cast<std::size_t>(i)];
      const std::string rel = std::string(names[s]) + "/r_" + std::to_string(split[s].size());
      c.name = rel;
      rasterizer.render(g, c, ro, r);
      Image im(size, size, 4);
      for (int p = 0; p < size * size; ++p) {
        const float a = r.alpha[static_cast<std::size_t>(p)];
        for (int k = 0; k < 3; ++k) im.data[4 * p + k] = a > 1e-6f ? std::min(1.0f, r.rgb[3 * p + k] / a) : 0.0f;
        im.data[4 * p + 3] = a;
      }
      fs::create_directories(fs::path(out) / names[s]);
      write_image(fs::path(out) / (rel + ".png"), im);
      split[s].push_back(c);
      paths[s].push_back("./" + rel);
      bar.update(static_cast<std::size_t>(i + 1));
    }
    bar.finish();
    for (int s = 0; s < 3; ++s)
      if (!split[s].empty())
        write_nerf_transforms(fs::path(out) / ("transforms_" + std::string(names[s]) + ".json"), split[s], paths[s],
                              no_box ? nullptr : &box);
    if (!quiet)
      std::fprintf(stderr, "nerfdata: %d train, %d val, %d test views at %dx%d in %s\n",
                   static_cast<int>(split[0].size()), static_cast<int>(split[1].size()),
                   static_cast<int>(split[2].size()), size, size, out.c_str());
    return 0;
  });
}
