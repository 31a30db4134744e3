// Camera files: INRIA cameras.json and NeRF transforms*.json.
#include <sd/splat/camera.h>

#include "checks.h"

SD_FUZZ_TARGET(cameras_json) {
  const auto path = sd::fuzz::scratch_file(data, size, "_cameras.json");
  return sd::fuzz::refusal_ok([&] {
    for (const sd::Camera& c : sd::read_cameras_json(path)) sd::fuzz::check_camera(c);
  });
}

SD_FUZZ_TARGET(transforms_json) {
  using sd::fuzz::check;
  const auto path = sd::fuzz::scratch_file(data, size, "_transforms.json");
  return sd::fuzz::refusal_ok([&] {
    const sd::NerfTransforms t = sd::read_nerf_transforms(path);
    for (const sd::NerfFrame& f : t.frames) sd::fuzz::check_camera(f.camera);
    if (t.box)
      for (int a = 0; a < 3; ++a)
        check(std::isfinite((*t.box)[a]) && std::isfinite((*t.box)[a + 3]) && (*t.box)[a] < (*t.box)[a + 3],
              "transforms: accepted a bad sd_box");
  });
}
