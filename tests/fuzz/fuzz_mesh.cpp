// Meshes: OBJ, OFF, PLY (ASCII and binary), STL (ASCII and binary), read by extension.
#include <sd/core/mesh/io.h>

#include "checks.h"

namespace {
bool run(const std::uint8_t* data, std::size_t size, const char* extension) {
  const auto path = sd::fuzz::scratch_file(data, size, extension);
  return sd::fuzz::refusal_ok([&] { sd::fuzz::check_mesh(sd::read_mesh(path)); });
}
}  // namespace

SD_FUZZ_TARGET(mesh_obj) { return run(data, size, ".obj"); }
SD_FUZZ_TARGET(mesh_off) { return run(data, size, ".off"); }
SD_FUZZ_TARGET(mesh_ply) { return run(data, size, ".ply"); }
SD_FUZZ_TARGET(mesh_stl) { return run(data, size, ".stl"); }
