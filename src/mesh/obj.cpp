#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/mesh.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace sd {
namespace fs = std::filesystem;

namespace {
// Parses the leading vertex index of an OBJ face token ("12", "12/4", "12//7", "-3/1/1").
bool parse_face_index(const char* b, const char* e, long& out) {
  auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && (r.ptr == e || *r.ptr == '/');
}
}  // namespace

Mesh read_obj(const fs::path& path) {
  std::ifstream in = open_input_file(path, kMaxTextBytes);
  std::vector<double> vs;
  std::vector<int> fs_;
  std::string line;
  long lineno = 0;
  std::vector<long> poly;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.size() < 2) continue;
    if (line[0] == 'v' && (line[1] == ' ' || line[1] == '\t')) {
      double x, y, z;
      if (std::sscanf(line.c_str() + 2, "%lf %lf %lf", &x, &y, &z) != 3)
        throw InvalidInput(path.string() + ":" + std::to_string(lineno) + ": malformed vertex");
      vs.insert(vs.end(), {x, y, z});
    } else if (line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      poly.clear();
      const char* p = line.c_str() + 2;
      const char* end = line.c_str() + line.size();
      while (p < end) {
        while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
        if (p >= end) break;
        const char* q = p;
        while (q < end && *q != ' ' && *q != '\t' && *q != '\r') ++q;
        long idx;
        if (!parse_face_index(p, q, idx) || idx == 0)
          throw InvalidInput(path.string() + ":" + std::to_string(lineno) + ": malformed face");
        const long nv = static_cast<long>(vs.size() / 3);
        long zero_based = idx > 0 ? idx - 1 : nv + idx;
        if (zero_based < 0 || zero_based >= nv)
          throw InvalidInput(path.string() + ":" + std::to_string(lineno) + ": face references vertex " +
                             std::to_string(idx) + " of " + std::to_string(nv));
        poly.push_back(zero_based);
        p = q;
      }
      if (poly.size() < 3)
        throw InvalidInput(path.string() + ":" + std::to_string(lineno) + ": face with fewer than 3 vertices");
      for (size_t k = 1; k + 1 < poly.size(); ++k)
        fs_.insert(fs_.end(), {static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
    }
  }
  return mesh_from_lists(vs, fs_);
}

Mesh mesh_from_lists(const std::vector<double>& vs, const std::vector<int>& fs_) {
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(vs.size() / 3), 3);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) m.V.row(i) << vs[3 * i], vs[3 * i + 1], vs[3 * i + 2];
  m.F.resize(static_cast<Eigen::Index>(fs_.size() / 3), 3);
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) m.F.row(i) << fs_[3 * i], fs_[3 * i + 1], fs_[3 * i + 2];
  return m;
}

std::vector<std::pair<int, int>> mesh_edges(const Mesh& mesh) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(static_cast<std::size_t>(mesh.F.rows()) * 3);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.F(f, k), b = mesh.F(f, (k + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  return edges;
}

Mesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  if (!lo.allFinite() || !hi.allFinite() || !(lo.array() < hi.array()).all())
    throw InvalidInput("box: needs x0 < x1, y0 < y1, z0 < z1");
  Mesh m;
  m.V.resize(8, 3);
  for (int k = 0; k < 8; ++k) m.V.row(k) << (k & 1 ? hi : lo).x(), (k & 2 ? hi : lo).y(), (k & 4 ? hi : lo).z();
  // Two triangles a face, counter-clockwise seen from outside.
  m.F.resize(12, 3);
  m.F << 0, 2, 3, 0, 3, 1,  // z = lo
      4, 5, 7, 4, 7, 6,     // z = hi
      0, 1, 5, 0, 5, 4,     // y = lo
      2, 6, 7, 2, 7, 3,     // y = hi
      0, 4, 6, 0, 6, 2,     // x = lo
      1, 3, 7, 1, 7, 5;     // x = hi
  return m;
}

void write_obj(const fs::path& path, const Mesh& mesh) {
  AtomicFile file(path);
  auto& out = file.stream();
  char buf[128];
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    int n = std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2));
    out.write(buf, n);
  }
  for (Eigen::Index i = 0; i < mesh.F.rows(); ++i) {
    int n = std::snprintf(buf, sizeof buf, "f %d %d %d\n", mesh.F(i, 0) + 1, mesh.F(i, 1) + 1, mesh.F(i, 2) + 1);
    out.write(buf, n);
  }
  file.commit();
}

}  // namespace sd
