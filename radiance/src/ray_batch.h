#pragma once
// The samples of a batch of rays marched through a NerfModel, ray after ray: what rendering
// (nerf.cpp) and training (nerf_train.cpp) evaluate the field on. Private to sd::radiance.
#include <sd/radiance/nerf.h>
#include <sd/radiance/occupancy.h>

#include <cstddef>
#include <vector>

namespace sd::detail {

// The samples of a batch of rays, ray after ray; start[r]..start[r+1] are ray r's.
struct RayBatch {
  std::vector<float> x, t, dt, dirs;
  std::vector<int> start{0};
  std::vector<float> xs, ts, dts;  // one ray's samples
  void clear() { x.clear(), t.clear(), dt.clear(), dirs.clear(), start.assign(1, 0); }
  std::size_t samples() const { return t.size(); }
  void add(const NerfModel& m, const float o[3], const float d[3], float jitter, int cap,
           const OccupancyGrid* occupancy = nullptr) {
    xs.resize(3 * static_cast<std::size_t>(cap)), ts.resize(static_cast<std::size_t>(cap)),
        dts.resize(static_cast<std::size_t>(cap));
    const int n = m.march(o, d, jitter, cap, xs.data(), ts.data(), dts.data(), occupancy);
    x.insert(x.end(), xs.begin(), xs.begin() + 3 * n);
    t.insert(t.end(), ts.begin(), ts.begin() + n);
    dt.insert(dt.end(), dts.begin(), dts.begin() + n);
    for (int s = 0; s < n; ++s) dirs.insert(dirs.end(), d, d + 3);
    start.push_back(start.back() + n);
  }
};

}  // namespace sd::detail
