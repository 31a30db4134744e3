#include <sd/core/error.h>
#include <sd/core/ply.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cstring>
#include <map>
#include <sstream>

namespace sd {
namespace fs = std::filesystem;

namespace {
[[noreturn]] void fail(const fs::path& p, const std::string& what) { throw InvalidInput(p.string() + ": " + what); }

template <class T>
T load_raw(const unsigned char* p, bool swap) {
  std::array<unsigned char, sizeof(T)> b;
  std::memcpy(b.data(), p, sizeof(T));
  if (swap) std::reverse(b.begin(), b.end());
  return std::bit_cast<T>(b);
}

template <class T>
void store_raw(unsigned char* p, T v, bool swap) {
  auto b = std::bit_cast<std::array<unsigned char, sizeof(T)>>(v);
  if (swap) std::reverse(b.begin(), b.end());
  std::memcpy(p, b.data(), sizeof(T));
}

}  // namespace

std::size_t ply_type_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 0;
}

bool PlyElement::has_list() const {
  return std::any_of(props.begin(), props.end(), [](const PlyProperty& p) { return p.is_list; });
}

std::size_t PlyElement::row_bytes() const {
  std::size_t s = 0;
  for (const auto& p : props) s += ply_type_size(p.type);
  return s;
}

bool parse_ply_type(const std::string& s, PlyType& t) {
  static const std::map<std::string, PlyType> names = {
      {"char", PlyType::Int8},      {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},    {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16},  {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},    {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32},  {"float32", PlyType::Float32}, {"double", PlyType::Float64},
      {"float64", PlyType::Float64}};
  auto it = names.find(s);
  if (it == names.end()) return false;
  t = it->second;
  return true;
}

const char* ply_type_name(PlyType t) {
  switch (t) {
    case PlyType::Int8:
      return "char";
    case PlyType::UInt8:
      return "uchar";
    case PlyType::Int16:
      return "short";
    case PlyType::UInt16:
      return "ushort";
    case PlyType::Int32:
      return "int";
    case PlyType::UInt32:
      return "uint";
    case PlyType::Float32:
      return "float";
    case PlyType::Float64:
      return "double";
  }
  return "float";
}

bool ply_needs_swap(PlyFormat format) {
  return (format == PlyFormat::BinaryBigEndian) == (std::endian::native == std::endian::little);
}

PlyHeader read_ply_header(std::istream& in, const fs::path& path) {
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
      if (f == "binary_little_endian")
        h.format = PlyFormat::BinaryLittleEndian;
      else if (f == "binary_big_endian")
        h.format = PlyFormat::BinaryBigEndian;
      else if (f == "ascii")
        h.format = PlyFormat::Ascii;
      else
        fail(path, "unknown PLY format '" + f + "'");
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
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, vt;
        ls >> ct >> vt >> p.name;
        if (!parse_ply_type(ct, p.count_type) || !parse_ply_type(vt, p.type) || p.name.empty())
          fail(path, "malformed list property '" + line + "'");
        p.is_list = true;
      } else {
        ls >> p.name;
        if (!parse_ply_type(t, p.type)) fail(path, "unknown property type '" + t + "' in '" + line + "'");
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

double ply_load_value(const unsigned char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::Int8:
      return static_cast<std::int8_t>(*p);
    case PlyType::UInt8:
      return *p;
    case PlyType::Int16:
      return load_raw<std::int16_t>(p, swap);
    case PlyType::UInt16:
      return load_raw<std::uint16_t>(p, swap);
    case PlyType::Int32:
      return load_raw<std::int32_t>(p, swap);
    case PlyType::UInt32:
      return load_raw<std::uint32_t>(p, swap);
    case PlyType::Float32:
      return load_raw<float>(p, swap);
    case PlyType::Float64:
      return load_raw<double>(p, swap);
  }
  return 0.0;
}

void ply_store_value(unsigned char* p, PlyType t, double v, bool swap) {
  switch (t) {
    case PlyType::Int8:
      *p = static_cast<unsigned char>(static_cast<std::int8_t>(v));
      break;
    case PlyType::UInt8:
      *p = static_cast<unsigned char>(v);
      break;
    case PlyType::Int16:
      store_raw(p, static_cast<std::int16_t>(v), swap);
      break;
    case PlyType::UInt16:
      store_raw(p, static_cast<std::uint16_t>(v), swap);
      break;
    case PlyType::Int32:
      store_raw(p, static_cast<std::int32_t>(v), swap);
      break;
    case PlyType::UInt32:
      store_raw(p, static_cast<std::uint32_t>(v), swap);
      break;
    case PlyType::Float32:
      store_raw(p, static_cast<float>(v), swap);
      break;
    case PlyType::Float64:
      store_raw(p, v, swap);
      break;
  }
}

void skip_ply_element(std::istream& in, const PlyElement& e, PlyFormat fmt, std::uint64_t& remaining,
                      const fs::path& path) {
  if (fmt == PlyFormat::Ascii) {
    std::string line;
    for (std::uint64_t i = 0; i < e.count; ++i)
      if (!std::getline(in, line)) fail(path, "truncated data in element '" + e.name + "'");
    return;
  }
  const bool swap = ply_needs_swap(fmt);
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
        const std::size_t cs = ply_type_size(p.count_type);
        if (!in.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(cs)) || remaining < cs)
          fail(path, "truncated data in element '" + e.name + "'");
        remaining -= cs;
        const double c = ply_load_value(buf, p.count_type, swap);
        if (!(c >= 0)) fail(path, "negative list length in element '" + e.name + "'");
        n = static_cast<std::uint64_t>(c);
      }
      const std::uint64_t skip = n * ply_type_size(p.type);
      if (skip > remaining) fail(path, "truncated data in element '" + e.name + "'");
      in.seekg(static_cast<std::streamoff>(skip), std::ios::cur);
      remaining -= skip;
    }
}

bool ply_parse_ascii_value(const char*& p, const char* end, PlyType t, double& out) {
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

}  // namespace sd
