#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/texture/textured_mesh.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

namespace sd {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& p, long line, const std::string& what) {
  throw InvalidInput(p.string() + ":" + std::to_string(line) + ": " + what);
}

std::string rest_of(const std::string& line, std::size_t from) {
  std::size_t b = line.find_first_not_of(" \t", from);
  if (b == std::string::npos) return {};
  std::size_t e = line.find_last_not_of(" \t\r");
  return line.substr(b, e - b + 1);
}

// One relative or absolute OBJ index (1-based, negative from the end) into [0, count).
long resolve(const fs::path& path, long line, const char* b, const char* e, long count, const char* what) {
  long idx = 0;
  const auto r = std::from_chars(b, e, idx);
  if (r.ec != std::errc() || r.ptr != e || idx == 0)
    fail(path, line, std::string("malformed ") + what + " index in a face");
  const long z = idx > 0 ? idx - 1 : count + idx;
  if (z < 0 || z >= count)
    fail(path, line,
         std::string("face references ") + what + " " + std::to_string(idx) + " of " + std::to_string(count));
  return z;
}

// A missing MTL leaves the texture unnamed (the tools say so); one that is not a regular file is an
// error naming it.
void read_mtl(TexturedMesh& m) {
  std::error_code ec;
  if (!fs::exists(m.mtl, ec)) return;
  std::istringstream in(read_text_file(m.mtl, kMaxJsonBytes));
  std::string line, current;
  while (std::getline(in, line)) {
    const std::string t = rest_of(line, 0);
    if (t.rfind("newmtl", 0) == 0)
      current = rest_of(t, 6);
    else if (t.rfind("map_Kd", 0) == 0 && (m.material.empty() || current == m.material) && m.texture.empty()) {
      // Options (-s, -o, …) before the file name are not supported: the last token is the file.
      std::string file = rest_of(t, 6);
      const auto sp = file.find_last_of(" \t");
      if (sp != std::string::npos && file[0] == '-') file = file.substr(sp + 1);
      m.texture = m.mtl.parent_path() / file;
    }
  }
}

}  // namespace

TexturedMesh read_textured_obj(const fs::path& path) {
  std::ifstream in = open_input_file(path, kMaxTextBytes);
  std::vector<double> vs, uvs;
  std::vector<int> faces, corners;
  TexturedMesh m;
  std::string line;
  long lineno = 0;
  struct Corner {
    long v, t;
  };
  std::vector<Corner> poly;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.size() < 2) continue;
    if (line[0] == 'v' && (line[1] == ' ' || line[1] == '\t')) {
      double x, y, z;
      if (std::sscanf(line.c_str() + 2, "%lf %lf %lf", &x, &y, &z) != 3) fail(path, lineno, "malformed vertex");
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
        fail(path, lineno, "non-finite vertex coordinates");
      vs.insert(vs.end(), {x, y, z});
    } else if (line[0] == 'v' && line[1] == 't' && line.size() > 2 && (line[2] == ' ' || line[2] == '\t')) {
      double u, v = 0;
      const int n = std::sscanf(line.c_str() + 3, "%lf %lf", &u, &v);
      if (n < 1 || !std::isfinite(u) || !std::isfinite(v)) fail(path, lineno, "malformed texture coordinate");
      uvs.insert(uvs.end(), {u, v});
    } else if (line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      poly.clear();
      const char* p = line.c_str() + 2;
      const char* end = line.c_str() + line.size();
      const long nv = static_cast<long>(vs.size() / 3), nt = static_cast<long>(uvs.size() / 2);
      while (p < end) {
        while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
        if (p >= end) break;
        const char* q = p;
        while (q < end && *q != ' ' && *q != '\t' && *q != '\r') ++q;
        const char* s1 = std::find(p, q, '/');
        Corner c{resolve(path, lineno, p, s1, nv, "vertex"), -1};
        if (s1 != q) {
          const char* s2 = std::find(s1 + 1, q, '/');
          if (s2 != s1 + 1) c.t = resolve(path, lineno, s1 + 1, s2, nt, "texture coordinate");
        }
        poly.push_back(c);
        p = q;
      }
      if (poly.size() < 3) fail(path, lineno, "face with fewer than 3 vertices");
      for (std::size_t k = 1; k + 1 < poly.size(); ++k)
        for (const std::size_t j : {std::size_t{0}, k, k + 1}) {
          faces.push_back(static_cast<int>(poly[j].v));
          corners.push_back(static_cast<int>(poly[j].t));
        }
    } else if (line.rfind("mtllib", 0) == 0 && m.mtl.empty()) {
      const std::string f = rest_of(line, 6);
      if (!f.empty()) m.mtl = path.parent_path() / f;
    } else if (line.rfind("usemtl", 0) == 0 && m.material.empty()) {
      m.material = rest_of(line, 6);
    }
  }
  m.mesh = mesh_from_lists(vs, faces);
  m.uv.resize(static_cast<Eigen::Index>(uvs.size() / 2), 2);
  for (Eigen::Index i = 0; i < m.uv.rows(); ++i) m.uv.row(i) << uvs[2 * i], uvs[2 * i + 1];
  m.fuv.resize(m.mesh.F.rows(), 3);
  for (Eigen::Index i = 0; i < m.fuv.rows(); ++i)
    m.fuv.row(i) << corners[3 * i], corners[3 * i + 1], corners[3 * i + 2];
  if (!m.mtl.empty()) read_mtl(m);
  return m;
}

void write_textured_obj(const fs::path& path, const TexturedMesh& m, const fs::path& texture) {
  if (m.fuv.rows() != m.mesh.F.rows()) throw InvalidInput(path.string() + ": texture corners do not match the faces");
  for (Eigen::Index f = 0; f < m.fuv.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.fuv(f, k) >= m.uv.rows())
        throw InvalidInput(path.string() + ": face " + std::to_string(f) + " references a missing texture coordinate");
  if (!m.mesh.V.allFinite() || !m.uv.allFinite()) throw InvalidInput(path.string() + ": non-finite coordinates");
  fs::path mtl_path = path;
  mtl_path.replace_extension(".mtl");
  const std::string material = "textured";
  if (!texture.empty()) {
    std::error_code ec;
    const fs::path dir = fs::absolute(path).parent_path();
    fs::path rel = fs::relative(fs::absolute(texture), dir, ec);
    if (ec || rel.empty()) rel = fs::absolute(texture);
    write_file_atomic(
        mtl_path, "# written by splatdeform\nnewmtl " + material + "\nKd 1 1 1\nmap_Kd " + rel.generic_string() + "\n");
  }
  std::ostringstream o;
  o.precision(17);
  o << "# written by splatdeform\n";
  if (!texture.empty()) o << "mtllib " << mtl_path.filename().string() << "\nusemtl " << material << "\n";
  for (Eigen::Index i = 0; i < m.mesh.V.rows(); ++i)
    o << "v " << m.mesh.V(i, 0) << " " << m.mesh.V(i, 1) << " " << m.mesh.V(i, 2) << "\n";
  for (Eigen::Index i = 0; i < m.uv.rows(); ++i) o << "vt " << m.uv(i, 0) << " " << m.uv(i, 1) << "\n";
  for (Eigen::Index f = 0; f < m.mesh.F.rows(); ++f) {
    o << "f";
    const bool t = m.face_textured(f);
    for (int k = 0; k < 3; ++k) {
      o << " " << m.mesh.F(f, k) + 1;
      if (t) o << "/" << m.fuv(f, k) + 1;
    }
    o << "\n";
  }
  write_file_atomic(path, o.str());
}

}  // namespace sd
