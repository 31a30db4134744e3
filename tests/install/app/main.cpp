// Reads a scene through the installed sd::splat, writes it as SPZ, reads that back and renders one
// view; then writes an edit file (a box around the scene moved by a tenth of its extent), reads it
// and applies it: prints "<gaussians> <sh degree> <gaussians read back> <covered pixels> <moved>
// <largest error of the moves against the translation>".
#include <sd/splat/camera.h>
#include <sd/splat/edit/apply.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: app SCENE OUT.spz EDIT.json\n");
    return 2;
  }
  try {
    const sd::Gaussians g = sd::read_gaussians(argv[1]);
    sd::write_gaussians(argv[2], g);
    const sd::Gaussians back = sd::read_gaussians(argv[2]);
    sd::OrbitOptions o;
    o.count = 1, o.width = 64, o.height = 64;
    const sd::Camera cam = sd::orbit_cameras(back.means, o).front();
    const sd::RenderResult r = sd::render(back, cam);
    int covered = 0;
    for (float a : r.alpha) covered += a > 0.5f;

    // An edit file of the library's format, read and applied through the installed sd::splat.
    const Eigen::Vector3f lo = g.means.colwise().minCoeff(), hi = g.means.colwise().maxCoeff();
    const Eigen::Vector3f pad = 0.01f * (hi - lo), by = 0.1f * (hi - lo);
    {
      std::ofstream f(argv[3]);
      f << "{\"splatdeform_edit\": 1, \"scene\": \"" << argv[1] << "\", \"edits\": [{\"inner\": {\"box\": [["
        << lo.x() - pad.x() << "," << lo.y() - pad.y() << "," << lo.z() - pad.z() << "], [" << hi.x() + pad.x() << ","
        << hi.y() + pad.y() << "," << hi.z() + pad.z() << "]]}, \"outer\": {\"offset\": 0.5}, \"target\": {\"ops\": "
        << "[{\"op\": \"translate\", \"by\": [" << by.x() << "," << by.y() << "," << by.z() << "]}]}}]}\n";
    }
    const sd::EditFile edit = sd::read_edit_file(argv[3]);
    sd::Gaussians moved = g;
    const sd::DeformStats st = sd::edit_gaussians(moved, sd::edit_chain(edit));
    const double error = ((moved.means - g.means).rowwise() - by.transpose()).cwiseAbs().maxCoeff();
    std::printf("%lld %d %lld %d %zu %.3g\n", static_cast<long long>(g.size()), g.sh_degree,
                static_cast<long long>(back.size()), covered, st.moved, error);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "app: %s\n", e.what());
    return 1;
  }
}
