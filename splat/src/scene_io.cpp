// PLY and .splat readers/writers for Gaussian scenes. See scene_io.h for the formats.
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/splat/scene_io.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace sd {
namespace fs = std::filesystem;

namespace {

struct PlyProp {
  std::string name;
  PlyType type = PlyType::Float32;
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProp> props;
  bool has_list() const {
    return std::any_of(props.begin(), props.end(), [](const PlyProp& p) { return p.is_list; });
  }
  std::size_t row_bytes() const;  // fixed-size rows only
};

struct PlyHeader {
  PlyFormat format = PlyFormat::BinaryLittleEndian;
  std::vector<std::string> comments;
  std::vector<PlyElement> elements;
  std::size_t header_bytes = 0;
};

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::Int8: case PlyType::UInt8: return 1;
    case PlyType::Int16: case PlyType::UInt16: return 2;
    case PlyType::Int32: case PlyType::UInt32: case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 0;
}

std::size_t PlyElement::row_bytes() const {
  std::size_t s = 0;
  for (const auto& p : props) s += type_size(p.type);
  return s;
}

bool parse_type(const std::string& s, PlyType& t) {
  static const std::map<std::string, PlyType> names = {
      {"char", PlyType::Int8},     {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},   {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16}, {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},   {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32}, {"float32", PlyType::Float32}, {"double", PlyType::Float64},
      {"float64", PlyType::Float64}};
  auto it = names.find(s);
  if (it == names.end()) return false;
  t = it->second;
  return true;
}

const char* type_name(PlyType t) {
  switch (t) {
    case PlyType::Int8: return "char";
    case PlyType::UInt8: return "uchar";
    case PlyType::Int16: return "short";
    case PlyType::UInt16: return "ushort";
    case PlyType::Int32: return "int";
    case PlyType::UInt32: return "uint";
    case PlyType::Float32: return "float";
    case PlyType::Float64: return "double";
  }
  return "float";
}

constexpr bool kHostLittle = std::endian::native == std::endian::little;

[[noreturn]] void fail(const fs::path& p, const std::string& what) { throw InvalidInput(p.string() + ": " + what); }

PlyHeader parse_header(std::istream& in, const fs::path& path) {
  PlyHeader h;
  std::string line;
  std::size_t bytes = 0;
  const std::size_t kMaxHeader = 1 << 20;
  // Bounded line reader: a binary file without newlines must not be read whole into one line.
  auto next_line = [&]() -> bool {
    line.clear();
    for (int c; (c = in.get()) != EOF;) {
      if (c == '\n') {
        bytes += line.size() + 1;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        return true;
      }
      line.push_back(static_cast<char>(c));
      if (line.size() > 4096) fail(path, "PLY header line longer than 4096 characters");
    }
    return false;
  };
  if (!next_line() || line != "ply") fail(path, "not a PLY file (missing 'ply' magic)");
  bool have_format = false, ended = false;
  while (next_line()) {
    if (bytes > kMaxHeader) fail(path, "PLY header longer than 1 MiB (no end_header?)");
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw.empty()) continue;
    if (kw == "format") {
      std::string f, ver;
      ls >> f >> ver;
      if (f == "binary_little_endian") h.format = PlyFormat::BinaryLittleEndian;
      else if (f == "binary_big_endian") h.format = PlyFormat::BinaryBigEndian;
      else if (f == "ascii") h.format = PlyFormat::Ascii;
      else fail(path, "unknown PLY format '" + f + "'");
      if (ver != "1.0") fail(path, "unsupported PLY version '" + ver + "'");
      have_format = true;
    } else if (kw == "comment") {
      h.comments.push_back(line.size() > 8 ? line.substr(8) : std::string());
    } else if (kw == "obj_info") {
      continue;
    } else if (kw == "element") {
      PlyElement e;
      std::string count;
      if (!(ls >> e.name >> count)) fail(path, "malformed element line '" + line + "'");
      auto r = std::from_chars(count.data(), count.data() + count.size(), e.count);
      if (r.ec != std::errc() || r.ptr != count.data() + count.size())
        fail(path, "element '" + e.name + "' has invalid count '" + count + "'");
      h.elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (h.elements.empty()) fail(path, "property before any element: '" + line + "'");
      PlyProp p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, vt;
        ls >> ct >> vt >> p.name;
        if (!parse_type(ct, p.count_type) || !parse_type(vt, p.type) || p.name.empty())
          fail(path, "malformed list property '" + line + "'");
        p.is_list = true;
      } else {
        ls >> p.name;
        if (!parse_type(t, p.type)) fail(path, "unknown property type '" + t + "' in '" + line + "'");
        if (p.name.empty()) fail(path, "property without a name: '" + line + "'");
      }
      for (const auto& q : h.elements.back().props)
        if (q.name == p.name) fail(path, "duplicate property '" + p.name + "'");
      h.elements.back().props.push_back(std::move(p));
    } else if (kw == "end_header") {
      ended = true;
      break;
    } else {
      fail(path, "unexpected header line '" + line + "'");
    }
  }
  if (!ended) fail(path, "PLY header has no end_header");
  if (!have_format) fail(path, "PLY header has no format line");
  h.header_bytes = bytes;
  return h;
}

template <class T>
T load_raw(const unsigned char* p, bool swap) {
  std::array<unsigned char, sizeof(T)> b;
  std::memcpy(b.data(), p, sizeof(T));
  if (swap) std::reverse(b.begin(), b.end());
  return std::bit_cast<T>(b);
}

double load_value(const unsigned char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::Int8: return static_cast<std::int8_t>(*p);
    case PlyType::UInt8: return *p;
    case PlyType::Int16: return load_raw<std::int16_t>(p, swap);
    case PlyType::UInt16: return load_raw<std::uint16_t>(p, swap);
    case PlyType::Int32: return load_raw<std::int32_t>(p, swap);
    case PlyType::UInt32: return load_raw<std::uint32_t>(p, swap);
    case PlyType::Float32: return load_raw<float>(p, swap);
    case PlyType::Float64: return load_raw<double>(p, swap);
  }
  return 0.0;
}

template <class T>
void store_raw(unsigned char* p, T v, bool swap) {
  auto b = std::bit_cast<std::array<unsigned char, sizeof(T)>>(v);
  if (swap) std::reverse(b.begin(), b.end());
  std::memcpy(p, b.data(), sizeof(T));
}

void store_value(unsigned char* p, PlyType t, double v, bool swap) {
  switch (t) {
    case PlyType::Int8: *p = static_cast<unsigned char>(static_cast<std::int8_t>(v)); break;
    case PlyType::UInt8: *p = static_cast<unsigned char>(v); break;
    case PlyType::Int16: store_raw(p, static_cast<std::int16_t>(v), swap); break;
    case PlyType::UInt16: store_raw(p, static_cast<std::uint16_t>(v), swap); break;
    case PlyType::Int32: store_raw(p, static_cast<std::int32_t>(v), swap); break;
    case PlyType::UInt32: store_raw(p, static_cast<std::uint32_t>(v), swap); break;
    case PlyType::Float32: store_raw(p, static_cast<float>(v), swap); break;
    case PlyType::Float64: store_raw(p, v, swap); break;
  }
}

// Where one vertex property goes: a float column of the scene or an extra property.
struct Dest {
  float* base = nullptr;  // value of row i at base[i * stride]
  Eigen::Index stride = 0;
  int extra = -1;
};

// Skips an element stored before the vertex element.
void skip_element(std::istream& in, const PlyElement& e, PlyFormat fmt, std::uint64_t& remaining,
                  const fs::path& path) {
  if (fmt == PlyFormat::Ascii) {
    std::string line;
    for (std::uint64_t i = 0; i < e.count; ++i)
      if (!std::getline(in, line)) fail(path, "truncated data in element '" + e.name + "'");
    return;
  }
  const bool swap = (fmt == PlyFormat::BinaryBigEndian) == kHostLittle;
  if (!e.has_list()) {
    const std::size_t rb = e.row_bytes();
    if (rb != 0 && e.count > remaining / rb)
      fail(path, "element '" + e.name + "' declares " + std::to_string(e.count) + " items, more than the file holds");
    in.seekg(static_cast<std::streamoff>(e.count * rb), std::ios::cur);
    remaining -= e.count * rb;
    return;
  }
  unsigned char buf[8];
  for (std::uint64_t i = 0; i < e.count; ++i)
    for (const auto& p : e.props) {
      std::uint64_t n = 1;
      if (p.is_list) {
        const std::size_t cs = type_size(p.count_type);
        if (!in.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(cs)) || remaining < cs)
          fail(path, "truncated data in element '" + e.name + "'");
        remaining -= cs;
        const double c = load_value(buf, p.count_type, swap);
        if (!(c >= 0)) fail(path, "negative list length in element '" + e.name + "'");
        n = static_cast<std::uint64_t>(c);
      }
      const std::uint64_t skip = n * type_size(p.type);
      if (skip > remaining) fail(path, "truncated data in element '" + e.name + "'");
      in.seekg(static_cast<std::streamoff>(skip), std::ios::cur);
      remaining -= skip;
    }
}

bool parse_ascii_value(const char*& p, const char* end, PlyType t, double& out) {
  while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) ++p;
  if (p >= end) return false;
  const char* q = p;
  if (*q == '+') ++q;
  std::from_chars_result r;
  if (t == PlyType::Float32) {
    float f = 0;  // parse as float: the shortest float text is not the nearest double's
    r = std::from_chars(q, end, f);
    out = f;
  } else if (t == PlyType::Float64) {
    r = std::from_chars(q, end, out);
  } else {
    long long v = 0;
    r = std::from_chars(q, end, v);
    out = static_cast<double>(v);
  }
  if (r.ec != std::errc() || (r.ptr < end && !std::isspace(static_cast<unsigned char>(*r.ptr)))) return false;
  p = r.ptr;
  return true;
}

Gaussians read_ply(const fs::path& path, const ReadOptions& options, ReadReport* report) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open");
  std::error_code ec;
  const std::uint64_t file_size = fs::file_size(path, ec);
  if (ec) throw IoError(path.string() + ": cannot stat: " + ec.message());
  PlyHeader h = parse_header(in, path);
  std::uint64_t remaining = file_size - std::min<std::uint64_t>(file_size, h.header_bytes);

  // Locate the vertex element; skip anything stored before it.
  std::size_t vi = h.elements.size();
  for (std::size_t i = 0; i < h.elements.size(); ++i)
    if (h.elements[i].name == "vertex") { vi = i; break; }
  if (vi == h.elements.size()) {
    for (const auto& e : h.elements)
      if (e.name == "chunk") fail(path, "PlayCanvas compressed PLY is not supported (decompress it first)");
    fail(path, "no 'vertex' element");
  }
  for (const auto& e : h.elements)
    if (e.name == "chunk")
      for (const auto& p : h.elements[vi].props)
        if (p.name == "packed_position") fail(path, "PlayCanvas compressed PLY is not supported (decompress it first)");
  for (std::size_t i = 0; i < vi; ++i) skip_element(in, h.elements[i], h.format, remaining, path);
  const PlyElement& ve = h.elements[vi];
  if (ve.has_list()) fail(path, "vertex element has a list property; not a 3DGS scene");

  // Map properties to destinations; check the required ones.
  const int P = static_cast<int>(ve.props.size());
  std::vector<int> known(P, -1);  // code: 0..2 xyz, 3..5 dc, 6 opacity, 7..9 scale, 10..13 rot, 100+j f_rest_j
  int max_rest = -1, rest_count = 0;
  std::vector<int> seen(14, 0);
  auto code_of = [](const std::string& n) -> int {
    static const std::map<std::string, int> codes = {
        {"x", 0}, {"y", 1}, {"z", 2}, {"f_dc_0", 3}, {"f_dc_1", 4}, {"f_dc_2", 5}, {"opacity", 6},
        {"scale_0", 7}, {"scale_1", 8}, {"scale_2", 9}, {"rot_0", 10}, {"rot_1", 11}, {"rot_2", 12}, {"rot_3", 13}};
    auto it = codes.find(n);
    if (it != codes.end()) return it->second;
    if (n.rfind("f_rest_", 0) == 0) {
      int j = -1;
      auto r = std::from_chars(n.data() + 7, n.data() + n.size(), j);
      if (r.ec == std::errc() && r.ptr == n.data() + n.size() && j >= 0 && j < 1000) return 100 + j;
    }
    return -1;
  };
  for (int k = 0; k < P; ++k) {
    known[k] = code_of(ve.props[k].name);
    if (known[k] >= 100) { max_rest = std::max(max_rest, known[k] - 100); ++rest_count; }
    else if (known[k] >= 0) seen[known[k]] = 1;
  }
  static const char* required[14] = {"x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                                     "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"};
  for (int c = 0; c < 14; ++c)
    if (!seen[c]) fail(path, std::string("missing required property '") + required[c] + "'");
  if (rest_count != max_rest + 1) fail(path, "f_rest_* properties are not numbered 0.." + std::to_string(rest_count - 1));
  int degree;
  switch (rest_count) {
    case 0: degree = 0; break;
    case 9: degree = 1; break;
    case 24: degree = 2; break;
    case 45: degree = 3; break;
    default: fail(path, std::to_string(rest_count) + " f_rest properties; expected 0, 9, 24 or 45 (SH degree 0..3)");
  }

  // Check the count against the file size before allocating.
  const std::uint64_t N = ve.count;
  const std::size_t row_bytes = ve.row_bytes();
  if (h.format == PlyFormat::Ascii) {
    if (N > remaining / (2 * static_cast<std::uint64_t>(P)))
      fail(path, "declares " + std::to_string(N) + " vertices but holds at most " +
                     std::to_string(remaining / (2 * P)) + " (truncated file or wrong count)");
  } else if (N > remaining / row_bytes) {
    fail(path, "declares " + std::to_string(N) + " vertices of " + std::to_string(row_bytes) + " bytes but only " +
                   std::to_string(remaining) + " bytes of data follow the header (truncated file or wrong count)");
  }
  if (N > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()))
    fail(path, "more than 2^31 Gaussians are not supported");

  Gaussians g;
  g.allocate(static_cast<Eigen::Index>(N), degree);  // every entry is written below
  g.comments = h.comments;
  g.source_format = h.format;
  const int K = (degree + 1) * (degree + 1) - 1;
  std::vector<Dest> dest(P);
  for (int k = 0; k < P; ++k) {
    const int c = known[k];
    Dest& d = dest[k];
    if (c < 0) {
      d.extra = static_cast<int>(g.extras.size());
      g.extras.push_back({ve.props[k].name, ve.props[k].type, std::vector<double>(N)});
    } else if (c <= 2) { d.base = g.means.data() + c; d.stride = 3; }
    else if (c <= 5) { d.base = g.sh.data() + (c - 3); d.stride = g.sh.cols(); }
    else if (c == 6) { d.base = g.opacity_logits.data(); d.stride = 1; }
    else if (c <= 9) { d.base = g.log_scales.data() + (c - 7); d.stride = 3; }
    else if (c <= 13) { d.base = g.rotations.data() + (c - 10); d.stride = 4; }
    else {
      const int j = c - 100, ch = j / K, coef = j % K;  // channel-major f_rest
      d.base = g.sh.data() + 3 * (coef + 1) + ch;
      d.stride = g.sh.cols();
    }
  }

  if (h.format == PlyFormat::Ascii) {
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const char* p = text.data();
    const char* end = p + text.size();
    for (std::uint64_t i = 0; i < N; ++i)
      for (int k = 0; k < P; ++k) {
        double v;
        if (!parse_ascii_value(p, end, ve.props[k].type, v))
          fail(path, p >= end ? "truncated data at vertex " + std::to_string(i)
                              : "vertex " + std::to_string(i) + ": malformed value for '" + ve.props[k].name + "'");
        if (dest[k].extra >= 0) g.extras[dest[k].extra].values[i] = v;
        else dest[k].base[i * dest[k].stride] = static_cast<float>(v);
      }
  } else {
    const bool swap = (h.format == PlyFormat::BinaryBigEndian) == kHostLittle;
    std::vector<std::size_t> offset(P);
    bool all_float = !swap;
    for (int k = 0, o = 0; k < P; ++k) {
      offset[k] = o;
      o += static_cast<int>(type_size(ve.props[k].type));
      all_float = all_float && ve.props[k].type == PlyType::Float32;
    }
    const std::size_t rows_per_chunk = std::max<std::size_t>(1, (4u << 20) / row_bytes);
    std::vector<unsigned char> buf(rows_per_chunk * row_bytes);
    for (std::uint64_t start = 0; start < N; start += rows_per_chunk) {
      const std::size_t rows = static_cast<std::size_t>(std::min<std::uint64_t>(rows_per_chunk, N - start));
      if (!in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(rows * row_bytes)))
        fail(path, "truncated data at vertex " + std::to_string(start + in.gcount() / row_bytes));
      for (std::size_t r = 0; r < rows; ++r) {
        const unsigned char* row = buf.data() + r * row_bytes;
        const std::size_t i = start + r;
        for (int k = 0; k < P; ++k) {
          const Dest& d = dest[k];
          if (d.extra >= 0) {
            g.extras[d.extra].values[i] = load_value(row + offset[k], ve.props[k].type, swap);
          } else if (all_float) {
            std::memcpy(d.base + i * d.stride, row + offset[k], 4);
          } else {
            d.base[i * d.stride] = static_cast<float>(load_value(row + offset[k], ve.props[k].type, swap));
          }
        }
      }
    }
  }

  // Validate values: NaN/Inf anywhere in the interpreted properties, zero quaternions. An infinite
  // opacity logit is accepted: it is opacity exactly 0 or 1 (real scenes, e.g. bulba.ply, have −inf
  // for pruned Gaussians); NaN is not.
  std::vector<bool> keep(N, true);
  std::size_t bad_nf = 0, bad_q = 0;
  std::uint64_t first_nf = N, first_q = N;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(N); ++i) {
    const bool finite = g.means.row(i).allFinite() && g.rotations.row(i).allFinite() &&
                        g.log_scales.row(i).allFinite() && !std::isnan(g.opacity_logits(i)) && g.sh.row(i).allFinite();
    if (!finite) {
      ++bad_nf;
      keep[i] = false;
      if (first_nf == N) first_nf = i;
    } else if (g.rotations.row(i).squaredNorm() == 0.0f) {
      ++bad_q;
      keep[i] = false;
      if (first_q == N) first_q = i;
    }
  }
  if ((bad_nf || bad_q) && !options.drop_invalid) {
    std::string msg;
    if (bad_nf) msg = std::to_string(bad_nf) + " Gaussians have NaN/Inf values (first: vertex " + std::to_string(first_nf) + ")";
    if (bad_q) msg += (msg.empty() ? "" : "; ") + std::to_string(bad_q) + " have a zero quaternion (first: vertex " + std::to_string(first_q) + ")";
    fail(path, msg + "; use --drop-invalid to skip them");
  }
  if (bad_nf || bad_q) g.filter(keep);
  if (report) {
    report->read = N;
    report->dropped_nonfinite = bad_nf;
    report->dropped_zero_quaternion = bad_q;
    report->file_bytes = file_size;
  }
  return g;
}

// One output column: where its value comes from.
struct OutProp {
  std::string name;
  PlyType type;
  const float* base = nullptr;  // known float column (row i at base[i * stride])
  Eigen::Index stride = 0;
  const ExtraProperty* extra = nullptr;  // or an extra; neither → zero
};

std::vector<OutProp> output_layout(const Gaussians& g, const WriteOptions& options) {
  std::vector<OutProp> out;
  auto find_extra = [&](const std::string& n) -> const ExtraProperty* {
    for (const auto& e : g.extras)
      if (e.name == n) return &e;
    return nullptr;
  };
  const char* xyz[3] = {"x", "y", "z"};
  for (int c = 0; c < 3; ++c) out.push_back({xyz[c], PlyType::Float32, g.means.data() + c, 3, nullptr});
  const char* nrm[3] = {"nx", "ny", "nz"};
  const bool have_normals = find_extra("nx") && find_extra("ny") && find_extra("nz");
  if (have_normals) {
    for (int c = 0; c < 3; ++c) out.push_back({nrm[c], find_extra(nrm[c])->type, nullptr, 0, find_extra(nrm[c])});
  } else if (options.zero_normals_if_missing && !find_extra("nx") && !find_extra("ny") && !find_extra("nz")) {
    for (int c = 0; c < 3; ++c) out.push_back({nrm[c], PlyType::Float32, nullptr, 0, nullptr});
  }
  const Eigen::Index cols = g.sh.cols();
  for (int c = 0; c < 3; ++c) out.push_back({"f_dc_" + std::to_string(c), PlyType::Float32, g.sh.data() + c, cols, nullptr});
  const int K = g.sh_coeffs() - 1;
  for (int j = 0; j < 3 * K; ++j)
    out.push_back({"f_rest_" + std::to_string(j), PlyType::Float32, g.sh.data() + 3 * (j % K + 1) + j / K, cols, nullptr});
  out.push_back({"opacity", PlyType::Float32, g.opacity_logits.data(), 1, nullptr});
  for (int c = 0; c < 3; ++c) out.push_back({"scale_" + std::to_string(c), PlyType::Float32, g.log_scales.data() + c, 3, nullptr});
  for (int c = 0; c < 4; ++c) out.push_back({"rot_" + std::to_string(c), PlyType::Float32, g.rotations.data() + c, 4, nullptr});
  for (const auto& e : g.extras) {
    if (have_normals && (e.name == "nx" || e.name == "ny" || e.name == "nz")) continue;
    out.push_back({e.name, e.type, nullptr, 0, &e});
  }
  return out;
}

void check_consistent(const fs::path& path, const Gaussians& g) {
  const Eigen::Index n = g.size();
  if (g.sh_degree < 0 || g.sh_degree > 3) fail(path, "SH degree must be 0..3");
  if (g.rotations.rows() != n || g.log_scales.rows() != n || g.opacity_logits.size() != n || g.sh.rows() != n ||
      g.sh.cols() != 3 * g.sh_coeffs())
    fail(path, "inconsistent Gaussian arrays (internal error)");
  for (const auto& e : g.extras)
    if (static_cast<Eigen::Index>(e.values.size()) != n) fail(path, "extra property '" + e.name + "' has wrong length");
}

void write_ply(const fs::path& path, const Gaussians& g, const WriteOptions& options) {
  check_consistent(path, g);
  const PlyFormat fmt = options.format.value_or(g.source_format);
  const std::vector<OutProp> layout = output_layout(g, options);
  std::string header = "ply\nformat ";
  header += fmt == PlyFormat::Ascii ? "ascii" : fmt == PlyFormat::BinaryBigEndian ? "binary_big_endian" : "binary_little_endian";
  header += " 1.0\n";
  for (const auto& c : g.comments) header += "comment " + c + "\n";
  header += "element vertex " + std::to_string(g.size()) + "\n";
  for (const auto& p : layout) header += std::string("property ") + type_name(p.type) + " " + p.name + "\n";
  header += "end_header\n";

  AtomicFile file(path);
  auto& out = file.stream();
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  const Eigen::Index N = g.size();
  auto value = [&](const OutProp& p, Eigen::Index i) -> double {
    if (p.base) return p.base[i * p.stride];
    if (p.extra) return p.extra->values[i];
    return 0.0;
  };
  if (fmt == PlyFormat::Ascii) {
    std::string line;
    char buf[64];
    for (Eigen::Index i = 0; i < N; ++i) {
      line.clear();
      for (std::size_t k = 0; k < layout.size(); ++k) {
        const OutProp& p = layout[k];
        const double v = value(p, i);
        std::to_chars_result r;
        if (p.type == PlyType::Float32) r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
        else if (p.type == PlyType::Float64) r = std::to_chars(buf, buf + sizeof buf, v);
        else r = std::to_chars(buf, buf + sizeof buf, static_cast<long long>(v));
        if (k) line += ' ';
        line.append(buf, r.ptr);
      }
      line += '\n';
      out.write(line.data(), static_cast<std::streamsize>(line.size()));
    }
  } else {
    const bool swap = (fmt == PlyFormat::BinaryBigEndian) == kHostLittle;
    std::size_t row_bytes = 0;
    for (const auto& p : layout) row_bytes += type_size(p.type);
    const std::size_t rows_per_chunk = std::max<std::size_t>(1, (4u << 20) / row_bytes);
    std::vector<unsigned char> buf(rows_per_chunk * row_bytes);
    for (Eigen::Index start = 0; start < N; start += static_cast<Eigen::Index>(rows_per_chunk)) {
      const Eigen::Index rows = std::min<Eigen::Index>(static_cast<Eigen::Index>(rows_per_chunk), N - start);
      unsigned char* w = buf.data();
      for (Eigen::Index i = start; i < start + rows; ++i)
        for (const auto& p : layout) {
          if (p.base && p.type == PlyType::Float32 && !swap) std::memcpy(w, p.base + i * p.stride, 4);
          else store_value(w, p.type, value(p, i), swap);
          w += type_size(p.type);
        }
      out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(rows * row_bytes));
    }
  }
  file.commit();
}

// ---- antimatter15 .splat ----

Gaussians read_splat(const fs::path& path, ReadReport* report) {
  std::error_code ec;
  const std::uint64_t size = fs::file_size(path, ec);
  if (ec) throw IoError(path.string() + ": cannot stat: " + ec.message());
  if (size % 32 != 0) fail(path, "size " + std::to_string(size) + " is not a multiple of 32 bytes (.splat records)");
  if (size / 32 > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max())) fail(path, "too many Gaussians");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open");
  const Eigen::Index N = static_cast<Eigen::Index>(size / 32);
  Gaussians g;
  g.resize(N, 0);
  std::vector<unsigned char> buf(32 * 65536);
  std::size_t bad = 0;
  for (Eigen::Index start = 0; start < N; start += 65536) {
    const Eigen::Index rows = std::min<Eigen::Index>(65536, N - start);
    if (!in.read(reinterpret_cast<char*>(buf.data()), rows * 32)) fail(path, "read failed (truncated?)");
    for (Eigen::Index r = 0; r < rows; ++r) {
      const unsigned char* p = buf.data() + 32 * r;
      const Eigen::Index i = start + r;
      for (int c = 0; c < 3; ++c) {
        g.means(i, c) = load_raw<float>(p + 4 * c, !kHostLittle);
        const float s = load_raw<float>(p + 12 + 4 * c, !kHostLittle);
        g.log_scales(i, c) = s > 0.0f ? std::log(s) : std::numeric_limits<float>::quiet_NaN();
        g.sh(i, c) = (p[24 + c] / 255.0f - 0.5f) / kShC0;
      }
      // Opacity 0 or 255 would give an infinite logit; clamp to the representable half-steps.
      const float a = std::clamp(p[27] / 255.0f, 0.5f / 255.0f, 254.5f / 255.0f);
      g.opacity_logits(i) = logit(a);
      for (int c = 0; c < 4; ++c) g.rotations(i, c) = (static_cast<float>(p[28 + c]) - 128.0f) / 128.0f;
      if (!g.means.row(i).allFinite() || !g.log_scales.row(i).allFinite()) ++bad;
    }
  }
  if (bad) fail(path, std::to_string(bad) + " splats have NaN/Inf or non-positive values");
  if (report) { report->read = N; report->file_bytes = size; }
  return g;
}

unsigned char to_u8(float v) { return static_cast<unsigned char>(std::clamp(std::lround(v), 0l, 255l)); }

void write_splat(const fs::path& path, const Gaussians& g) {
  check_consistent(path, g);
  AtomicFile file(path);
  std::vector<unsigned char> rec(32);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      store_raw(rec.data() + 4 * c, g.means(i, c), !kHostLittle);
      store_raw(rec.data() + 12 + 4 * c, std::exp(g.log_scales(i, c)), !kHostLittle);
      rec[24 + c] = to_u8((0.5f + kShC0 * g.sh(i, c)) * 255.0f);
    }
    rec[27] = to_u8(sigmoid(g.opacity_logits(i)) * 255.0f);
    Eigen::Vector4f q = g.rotations.row(i).transpose();
    q /= q.norm();
    for (int c = 0; c < 4; ++c) rec[28 + c] = to_u8(q(c) * 128.0f + 128.0f);
    file.stream().write(reinterpret_cast<const char*>(rec.data()), 32);
  }
  file.commit();
}


}  // namespace

Gaussians read_gaussians(const fs::path& path, const ReadOptions& options, ReadReport* report) {
  if (!fs::exists(path)) throw IoError(path.string() + ": no such file");
  if (lower_extension(path) == ".splat") return read_splat(path, report);
  return read_ply(path, options, report);
}

void write_gaussians(const fs::path& path, const Gaussians& g, const WriteOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == ".splat") return write_splat(path, g);
  if (ext != ".ply") fail(path, "unknown scene extension '" + ext + "' (use .ply or .splat)");
  write_ply(path, g, options);
}

bool is_gaussian_ply(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open");
  PlyHeader h;
  try {
    h = parse_header(in, path);
  } catch (const InvalidInput&) {
    return false;
  }
  for (const auto& e : h.elements) {
    if (e.name != "vertex") continue;
    int found = 0;
    for (const auto& p : e.props)
      found += p.name == "x" || p.name == "f_dc_0" || p.name == "opacity" || p.name == "scale_0" || p.name == "rot_0";
    return found == 5;
  }
  return false;
}

bool marked_mip_splatting(const Gaussians& g) {
  for (const auto& c : g.comments)
    if (c.find("SplatRenderMode: mip") != std::string::npos) return true;
  return false;
}

}  // namespace sd
