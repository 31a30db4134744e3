// Textured OBJ (vt corners, mtllib, usemtl) and per-vertex signal files (CSV, JSON) for
// texturetransfer and cagetransfer.
#include <sd/core/coords/signal.h>
#include <sd/core/texture/textured_mesh.h>

#include <cmath>

#include "checks.h"

SD_FUZZ_TARGET(mesh_textured_obj) {
  const auto path = sd::fuzz::scratch_file(data, size, ".obj");
  return sd::fuzz::refusal_ok([&] {
    const sd::TexturedMesh m = sd::read_textured_obj(path);
    sd::fuzz::check_mesh(m.mesh);
    sd::fuzz::check(m.fuv.rows() == m.mesh.F.rows(), "textured obj: corner rows differ from faces");
    sd::fuzz::check(m.uv.allFinite(), "textured obj: accepted a non-finite texture coordinate");
    if (m.fuv.size() > 0)
      sd::fuzz::check(m.fuv.minCoeff() >= -1 && m.fuv.maxCoeff() < m.uv.rows(),
                      "textured obj: accepted a texture index out of range");
  });
}

namespace {
// A signal of 3 rows (the reader is told how many to expect, as the tool is).
bool signal(const std::uint8_t* data, std::size_t size, const char* extension) {
  const auto path = sd::fuzz::scratch_file(data, size, extension);
  return sd::fuzz::refusal_ok([&] {
    const sd::Signal s = sd::read_signal(path, 3, "rows", false);
    sd::fuzz::check(s.values.rows() == 3 && s.values.cols() > 0, "signal: accepted a wrong row count");
    sd::fuzz::check(s.values.allFinite(), "signal: accepted a non-finite value");
    sd::fuzz::check(static_cast<Eigen::Index>(s.names.size()) == s.values.cols(), "signal: names differ from columns");
    if (s.labels)
      sd::fuzz::check(s.classes >= 1 && s.classes <= sd::kMaxClasses && s.values.minCoeff() >= 0, "signal: bad labels");
  });
}
}  // namespace

SD_FUZZ_TARGET(signal_csv) { return signal(data, size, ".csv"); }
SD_FUZZ_TARGET(signal_json) { return signal(data, size, ".json"); }
