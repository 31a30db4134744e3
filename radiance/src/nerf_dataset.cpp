// NeRF datasets: transforms files read into frames and images, held-out splits, camera rays.
#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/volume.h>
#include <sd/radiance/warp.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace sd {

namespace fs = std::filesystem;

Dataset read_frames(const std::vector<NerfFrame>& frames, const std::string& where, int downscale) {
  if (downscale < 1 || downscale > 64)
    throw InvalidInput("downscale must be in 1..64, not " + std::to_string(downscale));
  if (frames.empty()) throw InvalidInput(where + ": no frames");
  Dataset d;
  for (const NerfFrame& f : frames) {
    if (!fs::exists(f.image))
      throw InvalidInput(where + ": image " + f.image.string() + " of frame '" + f.camera.name + "' not found");
    Image img = read_image(f.image);
    if (img.channels != 3 && img.channels != 4)
      throw InvalidInput(f.image.string() + ": expected an RGB or RGBA image, it has " + std::to_string(img.channels) +
                         " channels");
    Camera c = f.camera;
    if (img.width != c.width || img.height != c.height)
      throw InvalidInput(f.image.string() + ": image is " + std::to_string(img.width) + "x" +
                         std::to_string(img.height) + ", " + where + " says " + std::to_string(c.width) + "x" +
                         std::to_string(c.height));
    if (downscale > 1) {
      const int w = img.width / downscale, h = img.height / downscale;
      if (w < 1 || h < 1)
        throw InvalidInput(f.image.string() + ": too small to downscale by " + std::to_string(downscale));
      Image s(w, h, img.channels);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          for (int ch = 0; ch < img.channels; ++ch) {
            float sum = 0;
            for (int dy = 0; dy < downscale; ++dy)
              for (int dx = 0; dx < downscale; ++dx) sum += img.at(x * downscale + dx, y * downscale + dy, ch);
            s.at(x, y, ch) = sum / static_cast<float>(downscale * downscale);
          }
      img = std::move(s);
      const double k = 1.0 / downscale;
      c.width = w, c.height = h, c.fx *= k, c.fy *= k, c.cx *= k, c.cy *= k;
    }
    d.cameras.push_back(c);
    d.images.push_back(std::move(img));
  }
  return d;
}

Dataset read_nerf_dataset(const fs::path& transforms, int downscale, BoxSource source) {
  const NerfTransforms t = read_nerf_transforms(transforms);
  if (t.frames.empty()) throw InvalidInput(transforms.string() + ": no frames");
  const SceneBox box = choose_scene_box(t, source, transforms.string());
  Dataset d = read_frames(t.frames, transforms.string(), downscale);
  d.bounds = box, d.box_lo = box.lo, d.box_hi = box.hi;
  return d;
}

FrameSplit holdout_split(const std::vector<NerfFrame>& frames, int every, const std::string& where) {
  if (every < 2)
    throw InvalidInput(where + ": --holdout every:N needs N >= 2 (every:1 would leave nothing to train on)");
  std::vector<const NerfFrame*> sorted;
  for (const NerfFrame& f : frames) sorted.push_back(&f);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const NerfFrame* a, const NerfFrame* b) { return a->image < b->image; });
  FrameSplit s;
  for (std::size_t k = 0; k < sorted.size(); ++k)
    (k % static_cast<std::size_t>(every) == 0 ? s.test : s.train).push_back(*sorted[k]);
  if (s.train.empty() || s.test.empty())
    throw InvalidInput(where + ": --holdout every:" + std::to_string(every) + " of its " +
                       std::to_string(frames.size()) + " frames leaves an empty " +
                       (s.train.empty() ? "training" : "test") + " split");
  return s;
}

void camera_ray(const Camera& c, double u, double v, float o[3], float d[3]) {
  const Eigen::Vector3d dc((u + 0.5 - c.cx) / c.fx, (v + 0.5 - c.cy) / c.fy, 1.0);
  const Eigen::Vector3d dw = (c.camera_to_world() * dc).normalized(), ow = c.centre();
  for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(ow(k)), d[k] = static_cast<float>(dw(k));
}

}  // namespace sd
