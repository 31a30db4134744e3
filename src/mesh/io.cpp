// OFF, PLY and STL mesh readers and writers (OBJ lives in obj.cpp; the PLY structure in ../ply.cpp).
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/mesh/io.h>
#include <sd/core/ply.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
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
  void skip_line() {
    while (p < end && *p != '\n') ++p;
  }
  template <class T>
  bool number(T& v) {
    std::string_view t;
    if (!next(t)) return false;
    auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    return r.ec == std::errc() && r.ptr == t.data() + t.size();
  }
};

void add_polygon(const fs::path& path, std::size_t face, const std::vector<long>& poly, long nv,
                 std::vector<int>& out) {
  if (poly.size() < 3) fail(path, "face " + std::to_string(face) + " has fewer than 3 vertices");
  for (long v : poly)
    if (v < 0 || v >= nv)
      fail(path,
           "face " + std::to_string(face) + " references vertex " + std::to_string(v) + " of " + std::to_string(nv));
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
    fail(path,
         "declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) + " faces, more than the file holds");
  std::vector<double> vs;
  vs.reserve(3 * nv);
  const std::size_t header_extra = magic == "COFF" ? 4 : magic == "NOFF" ? 3 : 0;
  for (long i = 0; i < nv; ++i) {
    double x, y, z;
    if (!t.number(x) || !t.number(y) || !t.number(z))
      fail(path, "vertex " + std::to_string(i) + " is malformed or missing");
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
  VertexAttributes unused;
  return read_ply_mesh(path, unused);
}

Mesh read_ply_mesh(const fs::path& path, VertexAttributes& attributes) {
  attributes = {};
  std::ifstream in = open_input_file(path, kMaxTextBytes);
  const PlyHeader h = read_ply_header(in, path);
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const bool ascii = h.format == PlyFormat::Ascii;
  const bool swap = ply_needs_swap(h.format);
  std::size_t pos = 0;
  const char* text = data.data();
  const char* const end = data.data() + data.size();
  auto value = [&](PlyType t) -> double {
    double v;
    if (ascii) {
      if (!ply_parse_ascii_value(text, end, t, v)) fail(path, text >= end ? "truncated data" : "malformed ASCII data");
      return v;
    }
    const std::size_t sz = ply_type_size(t);
    if (pos + sz > data.size()) fail(path, "truncated data");
    v = ply_load_value(reinterpret_cast<const unsigned char*>(data.data()) + pos, t, swap);
    pos += sz;
    return v;
  };
  std::vector<double> vs;
  std::vector<int> fs_;
  long nv = -1;
  std::vector<long> poly;
  for (const PlyElement& e : h.elements) {
    // Each item needs at least one byte per property (binary) or two characters (ASCII).
    if (e.count > data.size() / std::max<std::size_t>(1, e.props.size()))
      fail(path, "element '" + e.name + "' declares " + std::to_string(e.count) + " items, more than the file holds");
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    int axis_of[3] = {-1, -1, -1};
    std::vector<int> column_of(e.props.size(), -1);  // vertex property → attribute column
    if (is_vertex) {
      for (std::size_t k = 0; k < e.props.size(); ++k)
        for (int a = 0; a < 3; ++a)
          if (!e.props[k].is_list && e.props[k].name == std::string(1, static_cast<char>('x' + a)))
            axis_of[a] = static_cast<int>(k);
      if (axis_of[0] < 0 || axis_of[1] < 0 || axis_of[2] < 0) fail(path, "vertex element lacks x, y or z");
      nv = static_cast<long>(e.count);
      vs.resize(3 * e.count);
      for (std::size_t k = 0; k < e.props.size(); ++k)
        if (!e.props[k].is_list && static_cast<int>(k) != axis_of[0] && static_cast<int>(k) != axis_of[1] &&
            static_cast<int>(k) != axis_of[2]) {
          column_of[k] = static_cast<int>(attributes.names.size());
          attributes.names.push_back(e.props[k].name);
        }
      attributes.values.resize(static_cast<Eigen::Index>(e.count), static_cast<Eigen::Index>(attributes.names.size()));
    }
    for (std::uint64_t i = 0; i < e.count; ++i)
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        if (!p.is_list) {
          const double v = value(p.type);
          for (int a = 0; a < 3; ++a)
            if (static_cast<int>(k) == axis_of[a]) vs[3 * i + a] = v;
          if (column_of[k] >= 0) attributes.values(static_cast<Eigen::Index>(i), column_of[k]) = v;
          continue;
        }
        const double n = value(p.count_type);
        if (!(n >= 0 && n <= 1000 && n == std::floor(n)))
          fail(path, "element '" + e.name + "' item " + std::to_string(i) + " has a bad list length");
        poly.resize(static_cast<std::size_t>(n));
        for (auto& v : poly) {
          // (A float index type, or a huge one, must not reach the integer conversion.)
          const double x = value(p.type);
          if (!(x == std::floor(x) && std::abs(x) < 2147483648.0))
            fail(path,
                 "element '" + e.name + "' item " + std::to_string(i) + " has a list entry that is not a vertex index");
          v = static_cast<long>(x);
        }
        if (is_face && (p.name == "vertex_indices" || p.name == "vertex_index")) {
          if (nv < 0) fail(path, "face element before vertex element");
          add_polygon(path, i, poly, nv, fs_);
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
      fail(path,
           "binary STL declares " + std::to_string(n) + " triangles but has " + std::to_string(data.size()) + " bytes");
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
    bool open = false, ended = false;
    while (t.next(w)) {
      if (ended) fail(path, "text after 'endsolid'");
      if (w == "facet") {
        if (open) fail(path, "facet " + std::to_string(facet) + " has no 'endfacet'");
        open = true;
      } else if (w == "vertex") {
        double x, y, z;
        if (!open) fail(path, "a vertex outside a facet (after facet " + std::to_string(facet) + ")");
        if (!t.number(x) || !t.number(y) || !t.number(z))
          fail(path, "facet " + std::to_string(facet) + ": malformed vertex");
        corner.push_back(vertex(x, y, z));
      } else if (w == "endfacet") {
        if (!open) fail(path, "'endfacet' without 'facet' (after facet " + std::to_string(facet) + ")");
        if (corner.size() != 3) fail(path, "facet " + std::to_string(facet) + " does not have 3 vertices");
        fs_.insert(fs_.end(), corner.begin(), corner.end());
        corner.clear();
        open = false;
        ++facet;
      } else if (w == "endsolid") {
        if (open) fail(path, "cut off inside facet " + std::to_string(facet) + " ('endsolid' before its 'endfacet')");
        ended = true;
        t.skip_line();  // the solid's name
      }
    }
    if (open) fail(path, "cut off inside facet " + std::to_string(facet) + " (no 'endfacet', no 'endsolid')");
    if (facet == 0) fail(path, "no facets found");
    if (!ended) fail(path, "no 'endsolid': the file is cut off after facet " + std::to_string(facet));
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
  for (Eigen::Index i = 0; i < m.F.rows(); ++i)
    f.stream() << "3 " << m.F(i, 0) << " " << m.F(i, 1) << " " << m.F(i, 2) << "\n";
  f.commit();
}

void write_ply_mesh(const fs::path& path, const Mesh& m) {
  write_ply_mesh(path, m, Eigen::MatrixX3d(), VertexAttributes{});
}

void write_ply_mesh(const fs::path& path, const Mesh& m, const Eigen::MatrixX3d& colours,
                    const VertexAttributes& attributes) {
  if (std::endian::native != std::endian::little) throw IoError("write_ply_mesh: big-endian hosts are not supported");
  if (colours.rows() != 0 && colours.rows() != m.V.rows())
    fail(path, std::to_string(colours.rows()) + " colours for " + std::to_string(m.V.rows()) + " vertices");
  if (attributes.values.rows() != (attributes.names.empty() ? attributes.values.rows() : m.V.rows()) ||
      attributes.values.cols() != static_cast<Eigen::Index>(attributes.names.size()))
    fail(path, "the vertex attributes do not match the vertices");
  for (const std::string& n : attributes.names) {
    const bool ok = !n.empty() && std::all_of(n.begin(), n.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
    });
    if (!ok || n == "x" || n == "y" || n == "z" || (colours.rows() && (n == "red" || n == "green" || n == "blue")))
      fail(path, "'" + n + "' cannot be a vertex property name");
  }
  AtomicFile f(path);
  f.stream() << "ply\nformat binary_little_endian 1.0\nelement vertex " << m.V.rows()
             << "\nproperty double x\nproperty double y\nproperty double z\n";
  if (colours.rows()) f.stream() << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const std::string& n : attributes.names)
    f.stream() << "property " << (n == "label" ? "int " : "float ") << n << "\n";
  f.stream() << "element face " << m.F.rows() << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::string row;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    row.clear();
    const double p[3] = {m.V(i, 0), m.V(i, 1), m.V(i, 2)};
    row.append(reinterpret_cast<const char*>(p), sizeof p);
    if (colours.rows())
      for (int c = 0; c < 3; ++c) {
        const double v = colours(i, c);
        row.push_back(static_cast<char>(
            static_cast<unsigned char>(std::lround(std::clamp(std::isfinite(v) ? v : 0.0, 0.0, 1.0) * 255))));
      }
    for (std::size_t k = 0; k < attributes.names.size(); ++k) {
      const double v = attributes.values(i, static_cast<Eigen::Index>(k));
      if (attributes.names[k] == "label") {
        const std::int32_t l =
            std::isfinite(v) ? static_cast<std::int32_t>(std::lround(std::clamp(v, -2147483648.0, 2147483647.0))) : -1;
        row.append(reinterpret_cast<const char*>(&l), 4);
      } else {
        const float x = static_cast<float>(v);
        row.append(reinterpret_cast<const char*>(&x), 4);
      }
    }
    f.stream().write(row.data(), static_cast<std::streamsize>(row.size()));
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

namespace {
// The first vertex with a NaN or infinite coordinate: refused wherever a mesh is read or written.
void require_finite(const fs::path& path, const Mesh& m) {
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    if (!m.V.row(i).allFinite()) fail(path, "non-finite vertex coordinates (vertex " + std::to_string(i) + ")");
}
}  // namespace

Mesh read_mesh(const fs::path& path) {
  if (!fs::exists(path)) throw IoError(path.string() + ": no such file");
  const std::string e = lower_extension(path);
  Mesh m;
  if (e == ".obj")
    m = read_obj(path);
  else if (e == ".off")
    m = read_off(path);
  else if (e == ".ply")
    m = read_ply_mesh(path);
  else if (e == ".stl")
    m = read_stl(path);
  else
    fail(path, "unknown mesh extension '" + e + "' (use .obj, .off, .ply or .stl)");
  require_finite(path, m);
  return m;
}

void write_mesh(const fs::path& path, const Mesh& mesh) {
  require_finite(path, mesh);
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
