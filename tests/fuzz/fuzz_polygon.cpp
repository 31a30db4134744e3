// 2D polygons: OBJ loops and "x y" text lists.
#include <sd/core/polygon/polygon.h>

#include "target.h"

namespace {
bool run(const std::uint8_t* data, std::size_t size, const char* extension) {
  using sd::fuzz::check;
  const auto path = sd::fuzz::scratch_file(data, size, extension);
  return sd::fuzz::refusal_ok([&] {
    const sd::Polygon2 p = sd::read_polygon(path);
    check(p.size() >= 3, "polygon: accepted fewer than 3 vertices");
    check(p.V.allFinite(), "polygon: accepted a non-finite vertex");
    check(sd::signed_area(p) >= 0, "polygon: not made counter-clockwise");
  });
}
}  // namespace

SD_FUZZ_TARGET(polygon_obj) { return run(data, size, ".obj"); }
SD_FUZZ_TARGET(polygon_txt) { return run(data, size, ".txt"); }
