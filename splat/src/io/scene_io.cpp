// PLY and .splat readers/writers for Gaussian scenes. See scene_io.h for the formats.
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/ply.h>
#include <sd/splat/scene_io.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "scene_io_internal.h"

namespace sd {
namespace fs = std::filesystem;

void detail::fail(const fs::path& p, const std::string& what) { throw InvalidInput(p.string() + ": " + what); }

// NaN/Inf anywhere in the interpreted properties and zero quaternions: refused, or dropped with
// ReadOptions::drop_invalid (counted in `report`).
void detail::check_values(Gaussians& g, const ReadOptions& options, ReadStats* report, const fs::path& path) {
  const std::uint64_t N = static_cast<std::uint64_t>(g.size());
  // An infinite opacity logit is accepted: it is opacity exactly 0 or 1 (real scenes, e.g. bulba.ply, have −inf
  // for pruned Gaussians); NaN is not. So is a log-scale of −inf: a scale of exactly 0 (a flat Gaussian, as a
  // .splat's zero scale or a pruning tool writes it); +inf is not.
  std::vector<bool> keep(N, true);
  std::size_t bad_nf = 0, bad_q = 0;
  std::uint64_t first_nf = N, first_q = N;
  auto log_scale_ok = [](float x) { return std::isfinite(x) || x == -std::numeric_limits<float>::infinity(); };
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(N); ++i) {
    const bool finite = g.means.row(i).allFinite() && g.rotations.row(i).allFinite() &&
                        log_scale_ok(g.log_scales(i, 0)) && log_scale_ok(g.log_scales(i, 1)) &&
                        log_scale_ok(g.log_scales(i, 2)) && !std::isnan(g.opacity_logits(i)) && g.sh.row(i).allFinite();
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
    if (bad_nf)
      msg = std::to_string(bad_nf) + " Gaussians have NaN/Inf values (first: vertex " + std::to_string(first_nf) + ")";
    if (bad_q)
      msg += (msg.empty() ? "" : "; ") + std::to_string(bad_q) + " have a zero quaternion (first: vertex " +
             std::to_string(first_q) + ")";
    throw InvalidValues(path.string() + ": " + msg);
  }
  if (bad_nf || bad_q) g.filter(keep);
  if (report) {
    report->dropped_nonfinite = bad_nf;
    report->dropped_zero_quaternion = bad_q;
  }
}

void detail::check_consistent(const fs::path& path, const Gaussians& g) {
  const Eigen::Index n = g.size();
  if (g.sh_degree < 0 || g.sh_degree > 3) fail(path, "SH degree must be 0..3");
  if (g.rotations.rows() != n || g.log_scales.rows() != n || g.opacity_logits.size() != n || g.sh.rows() != n ||
      g.sh.cols() != 3 * g.sh_coeffs())
    fail(path, "inconsistent Gaussian arrays (internal error)");
  for (const auto& e : g.extras)
    if (static_cast<Eigen::Index>(e.values.size()) != n) fail(path, "extra property '" + e.name + "' has wrong length");
}

std::vector<unsigned char> detail::read_whole_file(const fs::path& path, std::uint64_t max_bytes) {
  const std::uint64_t size = check_input_file(path);
  if (size > max_bytes)
    fail(path, "file of " + std::to_string(size) + " bytes is larger than this format allows (" +
                   std::to_string(max_bytes) + ")");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open");
  std::vector<unsigned char> data(static_cast<std::size_t>(size));
  if (size && !in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(size)))
    throw IoError(path.string() + ": read failed");
  return data;
}

namespace {

constexpr bool kHostLittle = std::endian::native == std::endian::little;

using detail::check_consistent;
using detail::check_values;
using detail::fail;

// Where one vertex property goes: a float column of the scene or an extra property.
struct Dest {
  float* base = nullptr;  // value of row i at base[i * stride]
  Eigen::Index stride = 0;
  int extra = -1;
};

// Where the vertex element is, after skipping the elements stored before it.
std::size_t locate_vertex_element(std::istream& in, const PlyHeader& h, std::uint64_t& remaining,
                                  const fs::path& path) {
  std::size_t vi = h.elements.size();
  for (std::size_t i = 0; i < h.elements.size(); ++i)
    if (h.elements[i].name == "vertex") {
      vi = i;
      break;
    }
  if (vi == h.elements.size()) fail(path, "no 'vertex' element");
  for (std::size_t i = 0; i < vi; ++i) skip_ply_element(in, h.elements[i], h.format, remaining, path);
  if (h.elements[vi].has_list()) fail(path, "vertex element has a list property; not a 3DGS scene");
  return vi;
}

// The meaning of each vertex property (0..2 xyz, 3..5 f_dc, 6 opacity, 7..9 scale, 10..13 rot,
// 100 + j f_rest_j, −1 extra) and the SH degree the f_rest count gives; the required ones checked.
struct PropertyMap {
  std::vector<int> known;
  int degree = 0;
};
PropertyMap map_properties(const PlyElement& ve, const fs::path& path) {
  const int P = static_cast<int>(ve.props.size());
  std::vector<int> known(P, -1);  // code: 0..2 xyz, 3..5 dc, 6 opacity, 7..9 scale, 10..13 rot, 100+j f_rest_j
  int max_rest = -1, rest_count = 0;
  std::vector<int> seen(14, 0);
  auto code_of = [](const std::string& n) -> int {
    static const std::map<std::string, int> codes = {
        {"x", 0},       {"y", 1},       {"z", 2},       {"f_dc_0", 3}, {"f_dc_1", 4}, {"f_dc_2", 5}, {"opacity", 6},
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
    if (known[k] >= 100) {
      max_rest = std::max(max_rest, known[k] - 100);
      ++rest_count;
    } else if (known[k] >= 0)
      seen[known[k]] = 1;
  }
  static const char* required[14] = {"x",       "y",       "z",       "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                                     "scale_0", "scale_1", "scale_2", "rot_0",  "rot_1",  "rot_2",  "rot_3"};
  for (int c = 0; c < 14; ++c)
    if (!seen[c]) fail(path, std::string("missing required property '") + required[c] + "'");
  if (rest_count != max_rest + 1)
    fail(path, "f_rest_* properties are not numbered 0.." + std::to_string(rest_count - 1));
  int degree;
  switch (rest_count) {
    case 0:
      degree = 0;
      break;
    case 9:
      degree = 1;
      break;
    case 24:
      degree = 2;
      break;
    case 45:
      degree = 3;
      break;
    default:
      fail(path, std::to_string(rest_count) + " f_rest properties; expected 0, 9, 24 or 45 (SH degree 0..3)");
  }
  return {known, degree};
}

// The declared vertex count against the bytes that follow the header, before anything is allocated.
void check_vertex_count(const PlyElement& ve, PlyFormat format, std::uint64_t remaining, const fs::path& path) {
  const int P = static_cast<int>(ve.props.size());
  const std::uint64_t N = ve.count;
  const std::size_t row_bytes = ve.row_bytes();
  if (format == PlyFormat::Ascii) {
    if (N > remaining / (2 * static_cast<std::uint64_t>(P)))
      fail(path, "declares " + std::to_string(N) + " vertices but holds at most " +
                     std::to_string(remaining / (2 * P)) + " (truncated file or wrong count)");
  } else if (N > remaining / row_bytes) {
    fail(path, "declares " + std::to_string(N) + " vertices of " + std::to_string(row_bytes) + " bytes but only " +
                   std::to_string(remaining) + " bytes of data follow the header (truncated file or wrong count)");
  }
  if (N > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()))
    fail(path, "more than 2^31 Gaussians are not supported");
}

// Where each property's values go: a float column of the scene or a new extra property.
std::vector<Dest> destinations(const PlyElement& ve, const std::vector<int>& known, int degree, Gaussians& g) {
  const std::uint64_t N = ve.count;
  const int P = static_cast<int>(ve.props.size());
  const int K = (degree + 1) * (degree + 1) - 1;
  std::vector<Dest> dest(P);
  // (An empty scene has no arrays: no offset from their null data pointers.)
  auto at = [](float* base, std::ptrdiff_t offset) { return base ? base + offset : nullptr; };
  for (int k = 0; k < P; ++k) {
    const int c = known[k];
    Dest& d = dest[k];
    if (c < 0) {
      d.extra = static_cast<int>(g.extras.size());
      g.extras.push_back({ve.props[k].name, ve.props[k].type, std::vector<double>(N)});
    } else if (c <= 2) {
      d.base = at(g.means.data(), c);
      d.stride = 3;
    } else if (c <= 5) {
      d.base = at(g.sh.data(), c - 3);
      d.stride = g.sh.cols();
    } else if (c == 6) {
      d.base = g.opacity_logits.data();
      d.stride = 1;
    } else if (c <= 9) {
      d.base = at(g.log_scales.data(), c - 7);
      d.stride = 3;
    } else if (c <= 13) {
      d.base = at(g.rotations.data(), c - 10);
      d.stride = 4;
    } else {
      const int j = c - 100, ch = j / K, coef = j % K;  // channel-major f_rest
      d.base = at(g.sh.data(), 3 * (coef + 1) + ch);
      d.stride = g.sh.cols();
    }
  }
  return dest;
}

void read_ascii_rows(std::istream& in, const PlyElement& ve, const std::vector<Dest>& dest, Gaussians& g,
                     const fs::path& path) {
  const std::uint64_t N = ve.count;
  const int P = static_cast<int>(ve.props.size());
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const char* p = text.data();
  const char* end = p + text.size();
  for (std::uint64_t i = 0; i < N; ++i)
    for (int k = 0; k < P; ++k) {
      double v;
      if (!ply_parse_ascii_value(p, end, ve.props[k].type, v))
        fail(path, p >= end ? "truncated data at vertex " + std::to_string(i)
                            : "vertex " + std::to_string(i) + ": malformed value for '" + ve.props[k].name + "'");
      if (dest[k].extra >= 0)
        g.extras[dest[k].extra].values[i] = v;
      else
        dest[k].base[i * dest[k].stride] = static_cast<float>(v);
    }
}

void read_binary_rows(std::istream& in, const PlyElement& ve, PlyFormat format, const std::vector<Dest>& dest,
                      Gaussians& g, const fs::path& path) {
  const std::uint64_t N = ve.count;
  const int P = static_cast<int>(ve.props.size());
  const std::size_t row_bytes = ve.row_bytes();
  const bool swap = ply_needs_swap(format);
  std::vector<std::size_t> offset(P);
  bool all_float = !swap;
  for (int k = 0, o = 0; k < P; ++k) {
    offset[k] = o;
    o += static_cast<int>(ply_type_size(ve.props[k].type));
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
          g.extras[d.extra].values[i] = ply_load_value(row + offset[k], ve.props[k].type, swap);
        } else if (all_float) {
          std::memcpy(d.base + i * d.stride, row + offset[k], 4);
        } else {
          d.base[i * d.stride] = static_cast<float>(ply_load_value(row + offset[k], ve.props[k].type, swap));
        }
      }
    }
  }
}

Gaussians read_ply(const fs::path& path, const ReadOptions& options, ReadStats* report) {
  std::ifstream in = open_input_file(path);
  std::error_code ec;
  const std::uint64_t file_size = fs::file_size(path, ec);
  if (ec) throw IoError(path.string() + ": cannot stat: " + ec.message());
  const PlyHeader h = read_ply_header(in, path);
  std::uint64_t remaining = file_size - std::min<std::uint64_t>(file_size, h.header_bytes);
  if (detail::is_compressed_ply(h)) {
    if (report) report->file_bytes = file_size;
    return detail::read_compressed_ply(in, h, remaining, path, options, report);
  }
  const PlyElement& ve = h.elements[locate_vertex_element(in, h, remaining, path)];
  const PropertyMap pm = map_properties(ve, path);
  check_vertex_count(ve, h.format, remaining, path);
  Gaussians g;
  g.allocate(static_cast<Eigen::Index>(ve.count), pm.degree);  // every entry is written below
  g.comments = h.comments;
  g.source_format = h.format;
  const std::vector<Dest> dest = destinations(ve, pm.known, pm.degree, g);
  if (h.format == PlyFormat::Ascii)
    read_ascii_rows(in, ve, dest, g, path);
  else
    read_binary_rows(in, ve, h.format, dest, g, path);
  if (report) {
    report->read = ve.count;
    report->file_bytes = file_size;
  }
  check_values(g, options, report, path);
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
  for (int c = 0; c < 3; ++c)
    out.push_back({"f_dc_" + std::to_string(c), PlyType::Float32, g.sh.data() + c, cols, nullptr});
  const int K = g.sh_coeffs() - 1;
  for (int j = 0; j < 3 * K; ++j)
    out.push_back(
        {"f_rest_" + std::to_string(j), PlyType::Float32, g.sh.data() + 3 * (j % K + 1) + j / K, cols, nullptr});
  out.push_back({"opacity", PlyType::Float32, g.opacity_logits.data(), 1, nullptr});
  for (int c = 0; c < 3; ++c)
    out.push_back({"scale_" + std::to_string(c), PlyType::Float32, g.log_scales.data() + c, 3, nullptr});
  for (int c = 0; c < 4; ++c)
    out.push_back({"rot_" + std::to_string(c), PlyType::Float32, g.rotations.data() + c, 4, nullptr});
  for (const auto& e : g.extras) {
    if (have_normals && (e.name == "nx" || e.name == "ny" || e.name == "nz")) continue;
    out.push_back({e.name, e.type, nullptr, 0, &e});
  }
  return out;
}

void write_ply(const fs::path& path, const Gaussians& g, const WriteOptions& options) {
  check_consistent(path, g);
  const PlyFormat fmt = options.format.value_or(g.source_format);
  const std::vector<OutProp> layout = output_layout(g, options);
  std::string header = "ply\nformat ";
  header += fmt == PlyFormat::Ascii             ? "ascii"
            : fmt == PlyFormat::BinaryBigEndian ? "binary_big_endian"
                                                : "binary_little_endian";
  header += " 1.0\n";
  for (const auto& c : g.comments) header += "comment " + c + "\n";
  header += "element vertex " + std::to_string(g.size()) + "\n";
  for (const auto& p : layout) header += std::string("property ") + ply_type_name(p.type) + " " + p.name + "\n";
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
        if (p.type == PlyType::Float32)
          r = std::to_chars(buf, buf + sizeof buf, static_cast<float>(v));
        else if (p.type == PlyType::Float64)
          r = std::to_chars(buf, buf + sizeof buf, v);
        else
          r = std::to_chars(buf, buf + sizeof buf, static_cast<long long>(v));
        if (k) line += ' ';
        line.append(buf, r.ptr);
      }
      line += '\n';
      out.write(line.data(), static_cast<std::streamsize>(line.size()));
    }
  } else {
    const bool swap = ply_needs_swap(fmt);
    std::size_t row_bytes = 0;
    for (const auto& p : layout) row_bytes += ply_type_size(p.type);
    const std::size_t rows_per_chunk = std::max<std::size_t>(1, (4u << 20) / row_bytes);
    std::vector<unsigned char> buf(rows_per_chunk * row_bytes);
    for (Eigen::Index start = 0; start < N; start += static_cast<Eigen::Index>(rows_per_chunk)) {
      const Eigen::Index rows = std::min<Eigen::Index>(static_cast<Eigen::Index>(rows_per_chunk), N - start);
      unsigned char* w = buf.data();
      for (Eigen::Index i = start; i < start + rows; ++i)
        for (const auto& p : layout) {
          if (p.base && p.type == PlyType::Float32 && !swap)
            std::memcpy(w, p.base + i * p.stride, 4);
          else
            ply_store_value(w, p.type, value(p, i), swap);
          w += ply_type_size(p.type);
        }
      out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(rows * row_bytes));
    }
  }
  file.commit();
}

// ---- antimatter15 .splat ----

Gaussians read_splat(const fs::path& path, const ReadOptions& options, ReadStats* report) {
  const std::uint64_t size = check_input_file(path);
  if (size % 32 != 0) fail(path, "size " + std::to_string(size) + " is not a multiple of 32 bytes (.splat records)");
  if (size / 32 > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()))
    fail(path, "too many Gaussians");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open");
  const Eigen::Index N = static_cast<Eigen::Index>(size / 32);
  Gaussians g;
  g.resize(N, 0);
  std::vector<unsigned char> buf(32 * static_cast<std::size_t>(std::min<Eigen::Index>(N, 65536)));
  for (Eigen::Index start = 0; start < N; start += 65536) {
    const Eigen::Index rows = std::min<Eigen::Index>(65536, N - start);
    if (!in.read(reinterpret_cast<char*>(buf.data()), rows * 32)) fail(path, "read failed (truncated?)");
    for (Eigen::Index r = 0; r < rows; ++r) {
      const unsigned char* p = buf.data() + 32 * r;
      const Eigen::Index i = start + r;
      for (int c = 0; c < 3; ++c) {
        g.means(i, c) = static_cast<float>(ply_load_value(p + 4 * c, PlyType::Float32, !kHostLittle));
        const float s = static_cast<float>(ply_load_value(p + 12 + 4 * c, PlyType::Float32, !kHostLittle));
        // (A zero scale is a log-scale of −inf, accepted; a negative one or NaN has none.)
        g.log_scales(i, c) = s >= 0.0f ? std::log(s) : std::numeric_limits<float>::quiet_NaN();
        g.sh(i, c) = (p[24 + c] / 255.0f - 0.5f) / kShC0;
      }
      // Opacity 0 or 255 would give an infinite logit; clamp to the representable half-steps.
      const float a = std::clamp(p[27] / 255.0f, 0.5f / 255.0f, 254.5f / 255.0f);
      g.opacity_logits(i) = logit(a);
      for (int c = 0; c < 4; ++c) g.rotations(i, c) = (static_cast<float>(p[28 + c]) - 128.0f) / 128.0f;
    }
  }
  if (report) report->read = N, report->file_bytes = size;
  // NaN/Inf positions, non-positive scales (NaN log-scales) and all-128 rotation bytes (a zero
  // quaternion): refused, or dropped with drop_invalid, as in PLY files.
  check_values(g, options, report, path);
  return g;
}

unsigned char to_u8(float v) { return static_cast<unsigned char>(std::clamp(std::lround(v), 0l, 255l)); }

}  // namespace

std::vector<unsigned char> splat_bytes(const Gaussians& g) {
  check_consistent("(scene)", g);
  std::vector<unsigned char> out(static_cast<std::size_t>(g.size()) * 32);
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    unsigned char* rec = out.data() + 32 * i;
    for (int c = 0; c < 3; ++c) {
      ply_store_value(rec + 4 * c, PlyType::Float32, g.means(i, c), !kHostLittle);
      ply_store_value(rec + 12 + 4 * c, PlyType::Float32, std::exp(g.log_scales(i, c)), !kHostLittle);
      rec[24 + c] = to_u8((0.5f + kShC0 * g.sh(i, c)) * 255.0f);
    }
    rec[27] = to_u8(sigmoid(g.opacity_logits(i)) * 255.0f);
    Eigen::Vector4f q = g.rotations.row(i).transpose();
    q /= q.norm();
    for (int c = 0; c < 4; ++c) rec[28 + c] = to_u8(q(c) * 128.0f + 128.0f);
  }
  return out;
}

namespace {

void write_splat(const fs::path& path, const Gaussians& g) {
  check_consistent(path, g);
  const std::vector<unsigned char> bytes = splat_bytes(g);
  AtomicFile file(path);
  file.stream().write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  file.commit();
}

// Which reader a file needs: by extension, or by its first bytes where the extension says
// nothing (SPZ is gzip or starts "NGSP", bundled SOG is a zip); the formats not read (glb, ksplat,
// LCC, CSV) get an error that names them and the way out.
enum class SceneFormat { Ply, Splat, Spz, Sog };
SceneFormat format_of(const fs::path& path) {
  const std::string ext = lower_extension(path);
  char head[4] = {0, 0, 0, 0};
  {
    std::ifstream in = open_input_file(path);
    in.read(head, 4);
  }
  const bool gzip = head[0] == '\x1f' && head[1] == '\x8b';
  const bool ngsp = std::string(head, 4) == "NGSP";
  const bool zip = head[0] == 'P' && head[1] == 'K' && head[2] == '\x03' && head[3] == '\x04';
  const bool gltf = std::string(head, 4) == "glTF";
  const std::string name = path.filename().string();
  const std::string ply = path.stem().string() + ".ply";
  auto convert = [&](const std::string& what) {
    fail(path, what + " scenes are not read; convert with splat-transform: splat-transform " + name + " " + ply);
  };
  if (name == "meta.json") return SceneFormat::Sog;
  if (name == "lod-meta.json") convert("SOG level-of-detail (lod-meta.json)");
  if (ext == ".ply") return SceneFormat::Ply;  // plain or compressed, told apart by the header
  if (ext == ".splat") return SceneFormat::Splat;
  if (ext == ".glb" || ext == ".gltf" || gltf) convert("glb / glTF splat");
  if (ext == ".ksplat") convert("ksplat");
  if (ext == ".lcc" || ext == ".lcc2") convert("LCC (XGrids)");
  if (ext == ".csv")
    fail(path,
         "CSV scenes are not read (splat-transform writes CSV for inspection, not for exchange): use the PLY it came "
         "from");
  if (ext == ".spz" || gzip || ngsp) return SceneFormat::Spz;
  if (ext == ".sog" || zip) return SceneFormat::Sog;
  return SceneFormat::Ply;
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// Largest differences between the scene written and what its file decodes to (`order[r]`: the
// scene's Gaussian in the file's row r).
void measure_loss(const Gaussians& g, const Gaussians& back, const std::vector<Eigen::Index>& order, WriteSummary& s) {
  const Eigen::Index N = g.size();
  if (back.size() != N)
    throw IoError("written scene reads back with " + std::to_string(back.size()) + " of " + std::to_string(N) +
                  " Gaussians");
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = Eigen::Vector3f::Constant(-INFINITY);
  const int K = std::min(g.sh_coeffs(), back.sh_coeffs());
  for (Eigen::Index r = 0; r < N; ++r) {
    const Eigen::Index i = order.empty() ? r : order[static_cast<std::size_t>(r)];
    lo = lo.cwiseMin(g.means.row(i).transpose()), hi = hi.cwiseMax(g.means.row(i).transpose());
    s.position = std::max<double>(s.position, (g.means.row(i) - back.means.row(r)).cwiseAbs().maxCoeff());
    for (int a = 0; a < 3; ++a)
      if (std::isfinite(g.log_scales(i, a)))
        s.log_scale = std::max<double>(s.log_scale, std::abs(g.log_scales(i, a) - back.log_scales(r, a)));
    Eigen::Vector4d q0 = g.rotations.row(i).transpose().cast<double>(),
                    q1 = back.rotations.row(r).transpose().cast<double>();
    const double dot = std::min(1.0, std::abs(q0.normalized().dot(q1.normalized())));
    s.rotation_deg = std::max(s.rotation_deg, 2.0 * std::acos(dot) * 180.0 / 3.14159265358979323846);
    s.opacity = std::max<double>(s.opacity, std::abs(sigmoid(g.opacity_logits(i)) - sigmoid(back.opacity_logits(r))));
    for (int c = 0; c < 3; ++c) s.colour = std::max<double>(s.colour, kShC0 * std::abs(g.sh(i, c) - back.sh(r, c)));
    for (int j = 3; j < 3 * K; ++j) s.sh_rest = std::max<double>(s.sh_rest, std::abs(g.sh(i, j) - back.sh(r, j)));
  }
  const double diag = N ? static_cast<double>((hi - lo).norm()) : 0.0;
  s.position_relative = diag > 0 ? s.position / diag : 0.0;
}

}  // namespace

std::string WriteSummary::describe() const {
  std::ostringstream o;
  o << format << ", " << bytes << " bytes";
  if (!lossy)
    o << ", lossless";
  else {
    o.precision(2);
    o << std::scientific << "; largest errors: position " << position << " (" << position_relative << " of the scene)"
      << std::fixed << ", rotation " << rotation_deg << " deg" << std::scientific << ", log-scale " << log_scale
      << ", opacity " << opacity << ", colour " << colour;
    if (sh_rest > 0) o << ", SH " << sh_rest;
  }
  if (reordered) o << "; Gaussians reordered";
  for (std::size_t k = 0; k < dropped.size(); ++k) o << (k ? ", " : "; dropped: ") << dropped[k];
  return o.str();
}

LoadedScene load_gaussians(const fs::path& path, const ReadOptions& options) {
  if (!fs::exists(path)) throw IoError(path.string() + ": no such file");
  LoadedScene r;
  switch (format_of(path)) {
    case SceneFormat::Splat:
      r.gaussians = read_splat(path, options, &r.stats);
      break;
    case SceneFormat::Spz:
      r.gaussians = detail::read_spz(path, options, &r.stats);
      break;
    case SceneFormat::Sog:
      r.gaussians = detail::read_sog(path, options, &r.stats);
      break;
    case SceneFormat::Ply:
      r.gaussians = read_ply(path, options, &r.stats);
      break;
  }
  if (r.stats.file_bytes == 0) {
    std::error_code ec;
    r.stats.file_bytes = static_cast<std::size_t>(fs::file_size(path, ec));
  }
  return r;
}

Gaussians read_gaussians(const fs::path& path, const ReadOptions& options) {
  return load_gaussians(path, options).gaussians;
}

bool is_scene_path(const fs::path& path) {
  const std::string ext = lower_extension(path);
  return ext == ".ply" || ext == ".splat" || ext == ".spz" || ext == ".sog" || path.filename() == "meta.json";
}

std::string scene_format_name(const fs::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".splat") return "splat";
  if (ext == ".spz") return "spz";
  std::string name = path.filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".ply") return ends_with(name, ".compressed.ply") ? "compressed-ply" : "ply";
  return "";
}

WriteSummary write_gaussians(const fs::path& path, const Gaussians& g, const WriteOptions& options) {
  const std::string ext = lower_extension(path);
  WriteSummary s;
  s.format = scene_format_name(path);
  std::vector<Eigen::Index> order;
  if (s.format == "splat") {
    write_splat(path, g);
    if (g.sh_degree > 0) s.dropped.push_back("SH bands 1-" + std::to_string(g.sh_degree));
    if (!g.comments.empty()) s.dropped.push_back("header comments");
  } else if (s.format == "spz") {
    detail::write_spz(path, g, options.spz_version);
    bool other_comments = false;
    for (const auto& c : g.comments) other_comments |= c.find("SplatRenderMode: mip") == std::string::npos;
    if (other_comments) s.dropped.push_back("header comments (the mip flag is kept)");
  } else if (s.format == "compressed-ply") {
    order = detail::write_compressed_ply(path, g);
    s.reordered = true;
  } else if (s.format == "ply") {
    write_ply(path, g, options);
  } else if (ext == ".sog") {
    fail(path,
         "SOG is not written here; write .compressed.ply or .spz, or convert a .ply with splat-transform: "
         "splat-transform " +
             path.stem().string() + ".ply " + path.filename().string());
  } else {
    fail(path, "unknown scene extension '" + ext + "' (use .ply, .compressed.ply, .spz or .splat)");
  }
  if (s.format != "ply")
    for (const auto& e : g.extras) s.dropped.push_back("property " + e.name);
  std::error_code ec;
  s.bytes = fs::file_size(path, ec);
  s.lossy = s.format != "ply";
  if (s.lossy && options.measure_loss) {
    const Gaussians back = read_gaussians(path);
    measure_loss(g, back, order, s);
  }
  return s;
}

bool is_gaussian_ply(const fs::path& path) {
  std::ifstream in = open_input_file(path);
  PlyHeader h;
  try {
    h = read_ply_header(in, path);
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
