// Reads a scene through the installed sd::splat, writes it as SPZ, reads that back and renders one
// view: prints "<gaussians> <sh degree> <gaussians read back> <covered pixels>".
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: app SCENE OUT.spz\n");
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
    std::printf("%lld %d %lld %d\n", static_cast<long long>(g.size()), g.sh_degree, static_cast<long long>(back.size()), covered);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "app: %s\n", e.what());
    return 1;
  }
}
