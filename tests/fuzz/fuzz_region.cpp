// Region files (`--region indices:FILE`, region entries of JSON files): JSON or an index list,
// then selected on a mesh as the tools do.
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/mesh/mesh.h>

#include "target.h"

namespace {
bool run(const std::uint8_t* data, std::size_t size, const char* extension) {
  static const sd::Mesh cube = sd::mesh_from_lists(
      {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1},
      {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7});
  const auto path = sd::fuzz::scratch_file(data, size, extension);
  return sd::fuzz::refusal_ok([&] {
    const sd::Region r = sd::parse_region("indices:" + path.string());
    const std::vector<bool> sel = sd::select_region(cube, r);
    sd::fuzz::check(sel.size() == static_cast<std::size_t>(cube.V.rows()), "region: selection of the wrong size");
  });
}
}  // namespace

SD_FUZZ_TARGET(region_json) { return run(data, size, ".json"); }
SD_FUZZ_TARGET(region_txt) { return run(data, size, ".txt"); }
