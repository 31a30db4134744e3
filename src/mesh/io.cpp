// OFF, PLY and STL mesh readers and writers (OBJ lives in mesh_obj.cpp).
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/io.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>
#include <vector>

namespace sd {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& p, const std::string& what) { throw InvalidInput(p.string() + ": " + what); }



// Whitespace tokenizer over a text buffer that skips '#' comments.
struct Tokens {
  const char* p;
  const char* end;
  bool next(std::string_view& tok) {
    for (;;) {
      while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
      if (p < end && *p == '#') {
        while (p < end && *p != '\n') ++p;
        continue;
      }
      break;
    }
    if (p >= end) return false;
    const char* b = p;
    while (p < end && !std::isspace(static_cast<unsigned char>(*p))) ++p;
    tok = std::string_view(b, p - b);
    return true;
  }
  template <class T>
  bool number(T& v) {
    std::string_view t;
    if (!next(t)) return false;
    auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    return r.ec == std::errc() && r.ptr == t.data() + t.size();
  }
};

void add_polygon(const fs::path& path, std::size_t face, const std::vector<long>& poly, long nv, std::vector<int>& out) {
  if (poly.size() < 3) fail(path, "face " + std::to_string(face) + " has fewer than 3 vertices");
  for (long v : poly)
    if (v < 0 || v >= nv)
      fail(path, "face " + std::to_string(face) + " references vertex " + std::to_string(v) + " of " + std::to_string(nv));
  for (std::size_t k = 1; k + 1 < poly.size(); ++k)
    out.insert(out.end(), {static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
}

}  // namespace

Mesh read_off(const fs::path& path) {
  const std::string text = read_text_file(path);
  Tokens t{text.data(), text.data() + text.size()};
  std::string_view magic;
  if (!t.next(magic) || (magic != "OFF" && magic != "COFF" && magic != "NOFF"))
    fail(path, "not an OFF file (missing 'OFF' header)");
  long nv, nf, ne;
  if (!t.number(nv) || !t.number(nf) || !t.number(ne) || nv < 0 || nf < 0) fail(path, "malformed OFF counts");
  // Every vertex needs at least 3 numbers ("0 0 0 " = 6 bytes), every face at least 4.
  if (static_cast<double>(nv) * 6 + static_cast<double>(nf) * 8 > static_cast<double>(text.size()))
    fail(path, "declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) + " faces, more than the file holds");
  std::vector<double> vs;
  vs.reserve(3 * nv);
  const std::size_t header_extra = magic == "COFF" ? 4 : magic == "NOFF" ? 3 : 0;
  for (long i = 0; i < nv; ++i) {
    double x, y, z;
    if (!t.number(x) || !t.number(y) || !t.number(z)) fail(path, "vertex " + std::to_string(i) + " is malformed or missing");
    vs.insert(vs.end(), {x, y, z});
    for (std::size_t k = 0; k < header_extra; ++k) {
      double skip;
      if (!t.number(skip)) fail(path, "vertex " + std::to_string(i) + " is malformed");
    }
  }
  std::vector<int> fs_;
  std::vector<long> poly;
  for (long f = 0; f < nf; ++f) {
    long k;
    if (!t.number(k) || k < 3 || k > 1000) fail(path, "face " + std::to_string(f) + " is malformed or missing");
    poly.resize(k);
    for (long j = 0; j < k; ++j)
      if (!t.number(poly[j])) fail(path, "face " + std::to_string(f) + " is malformed");
    add_polygon(path, f, poly, nv, fs_);
    // OFF faces may carry a colour after the indices: skip to the end of the line.
    while (t.p < t.end && *t.p != '\n') ++t.p;
  }
  return mesh_from_lists(vs, fs_);
}

Mesh read_ply_mesh(const fs::path& path) {
  const std::string data = read_text_file(path);
  const std::size_t hend = data.find("end_header");
  if (data.rfind("ply", 0) != 0 || hend == std::string::npos) fail(path, "not a PLY file");
  const std::size_t body = data.find('\n', hend) + 1;
  std::istringstream hs(data.substr(0, hend));
  std::string line, format;
  struct Prop { std::string name, type, count_type; bool list = false; };
  struct Elem { std::string name; std::uint64_t count = 0; std::vector<Prop> props; };
  std::vector<Elem> elems;
  while (std::getline(hs, line)) {
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw == "format") ls >> format;
    else if (kw == "element") {
      Elem e;
      if (!(ls >> e.name >> e.count)) fail(path, "malformed element line '" + line + "'");
      elems.push_back(e);
    } else if (kw == "property") {
      if (elems.empty()) fail(path, "property before element");
      Prop p;
      ls >> p.type;
      if (p.type == "list") {
        p.list = true;
        ls >> p.count_type >> p.type;
      }
      ls >> p.name;
      elems.back().props.push_back(p);
    }
  }
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
    fail(path, "unknown PLY format '" + format + "'");
  static const std::map<std::string, int> sizes = {{"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},
                                                   {"short", 2}, {"ushort", 2}, {"int16", 2},  {"uint16", 2},
                                                   {"int", 4},   {"uint", 4},   {"int32", 4},  {"uint32", 4},
                                                   {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  for (const auto& e : elems)
    for (const auto& p : e.props)
      if (!sizes.count(p.type) || (p.list && !sizes.count(p.count_type)))
        fail(path, "unknown property type in element '" + e.name + "'");
  const bool ascii = format == "ascii";
  const bool swap = (format == "binary_big_endian") == (std::endian::native == std::endian::little);
  std::size_t pos = body;
  Tokens tok{data.data() + body, data.data() + data.size()};
  auto read_bin = [&](const std::string& type) -> double {
    const int sz = sizes.at(type);
    if (pos + sz > data.size()) fail(path, "truncated data");
    unsigned char b[8];
    std::memcpy(b, data.data() + pos, sz);
    if (swap) std::reverse(b, b + sz);
    pos += sz;
    if (type == "char" || type == "int8") return static_cast<std::int8_t>(b[0]);
    if (type == "uchar" || type == "uint8") return b[0];
    if (type == "short" || type == "int16") { std::int16_t v; std::memcpy(&v, b, 2); return v; }
    if (type == "ushort" || type == "uint16") { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
    if (type == "int" || type == "int32") { std::int32_t v; std::memcpy(&v, b, 4); return v; }
    if (type == "uint" || type == "uint32") { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
    if (type == "float" || type == "float32") { float v; std::memcpy(&v, b, 4); return v; }
    double v;
    std::memcpy(&v, b, 8);
    return v;
  };
  auto read_val = [&](const std::string& type) -> double {
    if (!ascii) return read_bin(type);
    double v;
    if (!tok.number(v)) fail(path, "truncated or malformed ASCII data");
    return v;
  };
  std::vector<double> vs;
  std::vector<int> fs_;
  long nv = -1;
  for (const auto& e : elems) {
    // Each item needs at least one byte per property (binary) or two characters (ASCII).
    if (e.count > (data.size() - body) / std::max<std::size_t>(1, e.props.size()))
      fail(path, "element '" + e.name + "' declares " + std::to_string(e.count) + " items, more than the file holds");
    if (e.name == "vertex") {
      int ix = -1, iy = -1, iz = -1;
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        if (e.props[k].name == "x") ix = static_cast<int>(k);
        if (e.props[k].name == "y") iy = static_cast<int>(k);
        if (e.props[k].name == "z") iz = static_cast<int>(k);
      }
      if (ix < 0 || iy < 0 || iz < 0) fail(path, "vertex element lacks x, y or z");
      nv = static_cast<long>(e.count);
      vs.resize(3 * e.count);
      std::vector<double> row(e.props.size());
      for (std::uint64_t i = 0; i < e.count; ++i) {
        for (std::size_t k = 0; k < e.props.size(); ++k) {
          if (e.props[k].list) {
            const long n = static_cast<long>(read_val(e.props[k].count_type));
            for (long j = 0; j < n; ++j) read_val(e.props[k].type);
          } else {
            row[k] = read_val(e.props[k].type);
          }
        }
        vs[3 * i] = row[ix];
        vs[3 * i + 1] = row[iy];
        vs[3 * i + 2] = row[iz];
      }
    } else {
      const bool is_face = e.name == "face";
      std::vector<long> poly;
      for (std::uint64_t i = 0; i < e.count; ++i)
        for (const auto& p : e.props) {
          if (!p.list) {
            read_val(p.type);
            continue;
          }
          const double n = read_val(p.count_type);
          if (!(n >= 0 && n <= 1000)) fail(path, "element '" + e.name + "' item " + std::to_string(i) + " has a bad list length");
          poly.resize(static_cast<std::size_t>(n));
          for (auto& v : poly) v = static_cast<long>(read_val(p.type));
          if (is_face && (p.name == "vertex_indices" || p.name == "vertex_index")) {
            if (nv < 0) fail(path, "face element before vertex element");
            add_polygon(path, i, poly, nv, fs_);
          }
        }
    }
  }
  if (nv < 0) fail(path, "no vertex element");
  return mesh_from_lists(vs, fs_);
}

Mesh read_stl(const fs::path& path) {
  const std::string data = read_text_file(path);
  std::vector<double> vs;
  std::vector<int> fs_;
  // Merge bit-identical corners (STL stores each facet's vertices separately).
  struct Key {
    double x, y, z;
    bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  struct Hash {
    std::size_t operator()(const Key& k) const {
      std::size_t h = std::hash<double>()(k.x);
      h = h * 1000003u ^ std::hash<double>()(k.y);
      return h * 1000003u ^ std::hash<double>()(k.z);
    }
  };
  std::unordered_map<Key, int, Hash> ids;
  auto vertex = [&](double x, double y, double z) {
    auto [it, added] = ids.emplace(Key{x, y, z}, static_cast<int>(vs.size() / 3));
    if (added) vs.insert(vs.end(), {x, y, z});
    return it->second;
  };
  const bool maybe_ascii = data.rfind("solid", 0) == 0;
  bool binary = !maybe_ascii;
  if (maybe_ascii && data.size() >= 84) {
    // Some binary STLs start with "solid" too: trust the size formula when it matches.
    std::uint32_t n;
    std::memcpy(&n, data.data() + 80, 4);
    if (84 + 50ull * n == data.size()) binary = true;
  }
  if (binary) {
    if (data.size() < 84) fail(path, "too short for a binary STL");
    std::uint32_t n;
    std::memcpy(&n, data.data() + 80, 4);
    if (84 + 50ull * n != data.size())
      fail(path, "binary STL declares " + std::to_string(n) + " triangles but has " + std::to_string(data.size()) + " bytes");
    fs_.reserve(3 * n);
    for (std::uint32_t t = 0; t < n; ++t) {
      const char* r = data.data() + 84 + 50ull * t + 12;
      int idx[3];
      for (int c = 0; c < 3; ++c) {
        float p[3];
        std::memcpy(p, r + 12 * c, 12);
        idx[c] = vertex(p[0], p[1], p[2]);
      }
      fs_.insert(fs_.end(), {idx[0], idx[1], idx[2]});
    }
  } else {
    Tokens t{data.data(), data.data() + data.size()};
    std::string_view w;
    std::vector<int> corner;
    long facet = 0;
    while (t.next(w)) {
      if (w == "vertex") {
        double x, y, z;
        if (!t.number(x) || !t.number(y) || !t.number(z)) fail(path, "facet " + std::to_string(facet) + ": malformed vertex");
        corner.push_back(vertex(x, y, z));
      } else if (w == "endfacet") {
        if (corner.size() != 3) fail(path, "facet " + std::to_string(facet) + " does not have 3 vertices");
        fs_.insert(fs_.end(), corner.begin(), corner.end());
        corner.clear();
        ++facet;
      }
    }
    if (facet == 0) fail(path, "no facets found");
  }
  return mesh_from_lists(vs, fs_);
}

void write_off(const fs::path& path, const Mesh& m) {
  AtomicFile f(path);
  char buf[128];
  f.stream() << "OFF\n" << m.V.rows() << " " << m.F.rows() << " 0\n";
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const int n = std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", m.V(i, 0), m.V(i, 1), m.V(i, 2));
    f.stream().write(buf, n);
  }
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) f.stream() << "3 " << m.F(i, 0) << " " << m.F(i, 1) << " " << m.F(i, 2) << "\n";
  f.commit();
}

void write_ply_mesh(const fs::path& path, const Mesh& m) {
  if (std::endian::native != std::endian::little) throw IoError("write_ply_mesh: big-endian hosts are not supported");
  AtomicFile f(path);
  f.stream() << "ply\nformat binary_little_endian 1.0\nelement vertex " << m.V.rows()
             << "\nproperty double x\nproperty double y\nproperty double z\nelement face " << m.F.rows()
             << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const double p[3] = {m.V(i, 0), m.V(i, 1), m.V(i, 2)};
    f.stream().write(reinterpret_cast<const char*>(p), sizeof p);
  }
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) {
    const unsigned char three = 3;
    const std::int32_t idx[3] = {m.F(i, 0), m.F(i, 1), m.F(i, 2)};
    f.stream().write(reinterpret_cast<const char*>(&three), 1);
    f.stream().write(reinterpret_cast<const char*>(idx), sizeof idx);
  }
  f.commit();
}

void write_stl(const fs::path& path, const Mesh& m) {
  AtomicFile f(path);
  char header[80] = {};
  std::snprintf(header, sizeof header, "binary STL written by splatdeform");
  f.stream().write(header, 80);
  const std::uint32_t n = static_cast<std::uint32_t>(m.F.rows());
  f.stream().write(reinterpret_cast<const char*>(&n), 4);
  for (Eigen::Index t = 0; t < m.F.rows(); ++t) {
    const Eigen::Vector3d a = m.V.row(m.F(t, 0)), b = m.V.row(m.F(t, 1)), c = m.V.row(m.F(t, 2));
    Eigen::Vector3d nrm = (b - a).cross(c - a);
    if (nrm.norm() > 0) nrm.normalize();
    float rec[12];
    for (int k = 0; k < 3; ++k) {
      rec[k] = static_cast<float>(nrm(k));
      rec[3 + k] = static_cast<float>(a(k));
      rec[6 + k] = static_cast<float>(b(k));
      rec[9 + k] = static_cast<float>(c(k));
    }
    f.stream().write(reinterpret_cast<const char*>(rec), sizeof rec);
    const std::uint16_t attr = 0;
    f.stream().write(reinterpret_cast<const char*>(&attr), 2);
  }
  f.commit();
}

Mesh read_mesh(const fs::path& path) {
  if (!fs::exists(path)) throw IoError(path.string() + ": no such file");
  const std::string e = lower_extension(path);
  if (e == ".obj") return read_obj(path);
  if (e == ".off") return read_off(path);
  if (e == ".ply") return read_ply_mesh(path);
  if (e == ".stl") return read_stl(path);
  fail(path, "unknown mesh extension '" + e + "' (use .obj, .off, .ply or .stl)");
}

void write_mesh(const fs::path& path, const Mesh& mesh) {
  for (Eigen::Index i = 0; i < mesh.F.rows(); ++i)
    for (int k = 0; k < 3; ++k)
      if (mesh.F(i, k) < 0 || mesh.F(i, k) >= mesh.V.rows())
        throw InvalidInput(path.string() + ": face " + std::to_string(i) + " references a missing vertex");
  const std::string e = lower_extension(path);
  if (e == ".obj") return write_obj(path, mesh);
  if (e == ".off") return write_off(path, mesh);
  if (e == ".ply") return write_ply_mesh(path, mesh);
  if (e == ".stl") return write_stl(path, mesh);
  fail(path, "unknown mesh extension '" + e + "' (use .obj, .off, .ply or .stl)");
}

}  // namespace sd
