// PlayCanvas compressed PLY ([splat-transform], SuperSplat's export): Gaussians in chunks of 256,
// each chunk's bounds as floats (`element chunk`: min/max of x y z, of the log-scales and,
// optionally, of the base colour 0.5 + C0·f_dc), every Gaussian as four uint32 (`element vertex`):
//   packed_position  x 11 bits | y 10 | z 11, unorm within the chunk's bounds
//   packed_rotation  2 bits: index (in rot_0..rot_3 order) of the largest |component|, then the
//                    other three in index order, 10 bits each: (v/1023 − 0.5)·√2; the largest is
//                    √(1 − Σ others²) (the quaternion is stored with it positive)
//   packed_scale     11 | 10 | 11 unorm log-scales within the chunk's bounds
//   packed_color     r | g | b | opacity, 8 bits each; colour within the chunk's colour bounds
//                    (or 0..1 without them), opacity as sigmoid(logit)
// and optional `element sh` of uchar f_rest_* (9, 24 or 45): f = ((v + 0.5)/256 − 0.5)·8, with 0
// and 255 meaning the ends of the range exactly. Written in Morton order of the means, so the
// chunks are compact and the quantization fine.
#include <sd/core/file.h>
#include <sd/splat/scene_io.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>

#include "scene_io_internal.h"

namespace sd::detail {
namespace fs = std::filesystem;

namespace {

constexpr bool kLittle = std::endian::native == std::endian::little;
constexpr int kChunk = 256;
constexpr const char* kChunkProps[18] = {
    "min_x",       "min_y",       "min_z",       "max_x", "max_y", "max_z", "min_scale_x", "min_scale_y", "min_scale_z",
    "max_scale_x", "max_scale_y", "max_scale_z", "min_r", "min_g", "min_b", "max_r",       "max_g",       "max_b"};
constexpr const char* kVertexProps[4] = {"packed_position", "packed_rotation", "packed_scale", "packed_color"};

const PlyElement* find_element(const PlyHeader& h, const std::string& name) {
  for (const auto& e : h.elements)
    if (e.name == name) return &e;
  return nullptr;
}

int find_prop(const PlyElement& e, const std::string& name) {
  for (std::size_t i = 0; i < e.props.size(); ++i)
    if (e.props[i].name == name) return static_cast<int>(i);
  return -1;
}

// Byte offsets of the named properties within one row (−1 where absent).
std::vector<int> offsets_of(const PlyElement& e, const std::vector<std::string>& names) {
  std::vector<int> within(e.props.size());
  int at = 0;
  for (std::size_t i = 0; i < e.props.size(); ++i)
    within[i] = at, at += static_cast<int>(ply_type_size(e.props[i].type));
  std::vector<int> out;
  for (const auto& n : names) {
    const int p = find_prop(e, n);
    out.push_back(p < 0 ? -1 : within[p]);
  }
  return out;
}

float unorm(std::uint32_t v, int bits) {
  const std::uint32_t t = (1u << bits) - 1;
  return static_cast<float>(v & t) / static_cast<float>(t);
}
float lerp(float a, float b, float t) { return a * (1.0f - t) + b * t; }

std::uint32_t pack_unorm(float v, int bits) {
  const float t = static_cast<float>((1u << bits) - 1);
  const float q = std::floor(v * t + 0.5f);
  return static_cast<std::uint32_t>(std::clamp(std::isnan(q) ? 0.0f : q, 0.0f, t));
}

// Where x lies between lo and hi, 0..1 (0 for a chunk whose range is below 1e-5, as the format's
// writer does; the decoded value is then lo, within 1e-5).
float normalize(float x, float lo, float hi) {
  if (x <= lo) return 0.0f;
  if (x >= hi) return 1.0f;
  return hi - lo < 1e-5f ? 0.0f : (x - lo) / (hi - lo);
}

// Morton code of a point with 10 bits per axis (its place in the scene's bounding box).
std::uint32_t spread10(std::uint32_t v) {
  v &= 0x3ff;
  v = (v | (v << 16)) & 0x030000ff;
  v = (v | (v << 8)) & 0x0300f00f;
  v = (v | (v << 4)) & 0x030c30c3;
  v = (v | (v << 2)) & 0x09249249;
  return v;
}

}  // namespace

bool is_compressed_ply(const PlyHeader& h) {
  const PlyElement* chunk = find_element(h, "chunk");
  const PlyElement* vertex = find_element(h, "vertex");
  return chunk && vertex && find_prop(*vertex, "packed_position") >= 0;
}

Gaussians read_compressed_ply(std::istream& in, const PlyHeader& h, std::uint64_t remaining, const fs::path& path,
                              const ReadOptions& options, ReadStats* report) {
  if (h.format == PlyFormat::Ascii) fail(path, "compressed PLY must be binary");
  const bool swap = ply_needs_swap(h.format);
  const PlyElement& chunk = *find_element(h, "chunk");
  const PlyElement& vertex = *find_element(h, "vertex");
  const PlyElement* sh = find_element(h, "sh");
  for (const auto& e : h.elements) {
    if (e.has_list()) fail(path, "compressed PLY element '" + e.name + "' has a list property");
    if (e.name != "chunk" && e.name != "vertex" && e.name != "sh")
      fail(path, "compressed PLY has an unexpected element '" + e.name + "'");
  }
  // Property types: floats for the bounds, uint32 for the packed words, uchar for SH.
  std::vector<std::string> names(std::begin(kChunkProps), std::end(kChunkProps));
  const bool chunk_colours = find_prop(chunk, "min_r") >= 0;
  for (int k = 0; k < (chunk_colours ? 18 : 12); ++k) {
    const int p = find_prop(chunk, names[k]);
    if (p < 0) fail(path, "compressed PLY chunk element lacks '" + names[k] + "'");
    if (chunk.props[p].type != PlyType::Float32)
      fail(path, "compressed PLY chunk property '" + names[k] + "' is not float");
  }
  std::vector<std::string> vnames(std::begin(kVertexProps), std::end(kVertexProps));
  for (const auto& n : vnames) {
    const int p = find_prop(vertex, n);
    if (p < 0) fail(path, "compressed PLY vertex element lacks '" + n + "'");
    if (vertex.props[p].type != PlyType::UInt32) fail(path, "compressed PLY vertex property '" + n + "' is not uint");
  }
  const std::uint64_t N = vertex.count;
  if (chunk.count != (N + kChunk - 1) / kChunk)
    fail(path, "compressed PLY has " + std::to_string(chunk.count) + " chunks for " + std::to_string(N) +
                   " Gaussians (expected " + std::to_string((N + kChunk - 1) / kChunk) + ")");
  int degree = 0;
  std::vector<std::string> shnames;
  if (sh) {
    const std::size_t n = sh->props.size();
    degree = n == 9 ? 1 : n == 24 ? 2 : n == 45 ? 3 : -1;
    if (degree < 0)
      fail(path, "compressed PLY sh element has " + std::to_string(n) + " properties (expected 9, 24 or 45)");
    if (sh->count != N)
      fail(path, "compressed PLY sh element has " + std::to_string(sh->count) + " rows for " + std::to_string(N) +
                     " Gaussians");
    for (std::size_t j = 0; j < n; ++j) {
      shnames.push_back("f_rest_" + std::to_string(j));
      const int p = find_prop(*sh, shnames.back());
      if (p < 0) fail(path, "compressed PLY sh element lacks '" + shnames.back() + "'");
      if (sh->props[p].type != PlyType::UInt8)
        fail(path, "compressed PLY sh property '" + shnames.back() + "' is not uchar");
    }
  }
  // Sizes against the file before anything is allocated.
  std::uint64_t need = 0;
  for (const auto& e : h.elements) {
    const std::uint64_t rb = e.row_bytes();
    if (e.count > (std::uint64_t(1) << 40) / std::max<std::uint64_t>(rb, 1))
      fail(path, "element '" + e.name + "' count is implausible");
    need += e.count * rb;
  }
  if (need > remaining)
    fail(path, "truncated: the header promises " + std::to_string(need) + " bytes of data, the file has " +
                   std::to_string(remaining));
  std::vector<std::vector<unsigned char>> data(h.elements.size());
  for (std::size_t k = 0; k < h.elements.size(); ++k) {
    data[k].resize(h.elements[k].count * h.elements[k].row_bytes());
    if (!data[k].empty() &&
        !in.read(reinterpret_cast<char*>(data[k].data()), static_cast<std::streamsize>(data[k].size())))
      fail(path, "read failed (truncated?)");
  }
  auto data_of = [&](const PlyElement& e) -> const std::vector<unsigned char>& {
    return data[static_cast<std::size_t>(&e - h.elements.data())];
  };
  const std::vector<int> co = offsets_of(chunk, names), vo = offsets_of(vertex, vnames);
  const std::size_t crow = chunk.row_bytes(), vrow = vertex.row_bytes();
  const auto& cdata = data_of(chunk);
  const auto& vdata = data_of(vertex);

  Gaussians g;
  g.allocate(static_cast<Eigen::Index>(N), degree);
  g.comments = h.comments;
  g.source_format = PlyFormat::BinaryLittleEndian;
  const float root2 = std::sqrt(2.0f);
  for (std::uint64_t i = 0; i < N; ++i) {
    const unsigned char* c = cdata.data() + (i / kChunk) * crow;
    auto bound = [&](int k) { return static_cast<float>(ply_load_value(c + co[k], PlyType::Float32, swap)); };
    const unsigned char* v = vdata.data() + i * vrow;
    auto word = [&](int k) { return static_cast<std::uint32_t>(ply_load_value(v + vo[k], PlyType::UInt32, swap)); };
    const auto r = static_cast<Eigen::Index>(i);
    const std::uint32_t pos = word(0), rot = word(1), scl = word(2), col = word(3);
    const float pt[3] = {unorm(pos >> 21, 11), unorm(pos >> 11, 10), unorm(pos, 11)};
    const float st[3] = {unorm(scl >> 21, 11), unorm(scl >> 11, 10), unorm(scl, 11)};
    const float ct[3] = {unorm(col >> 24, 8), unorm(col >> 16, 8), unorm(col >> 8, 8)};
    for (int a = 0; a < 3; ++a) {
      g.means(r, a) = lerp(bound(a), bound(3 + a), pt[a]);
      g.log_scales(r, a) = lerp(bound(6 + a), bound(9 + a), st[a]);
      const float colour = chunk_colours ? lerp(bound(12 + a), bound(15 + a), ct[a]) : ct[a];
      g.sh(r, a) = (colour - 0.5f) / kShC0;
    }
    const float alpha = unorm(col, 8);
    g.opacity_logits(r) = -std::log(1.0f / alpha - 1.0f);  // ±inf at 0 and 1: opacity exactly 0 / 1
    const int largest = static_cast<int>(rot >> 30);
    float q[4], sum = 0.0f;
    for (int k = 0, slot = 0; k < 4; ++k) {
      if (k == largest) continue;
      const int shift = 20 - 10 * slot++;
      q[k] = (unorm(rot >> shift, 10) - 0.5f) * root2;
      sum += q[k] * q[k];
    }
    q[largest] = std::sqrt(std::max(0.0f, 1.0f - sum));
    for (int k = 0; k < 4; ++k) g.rotations(r, k) = q[k];
  }
  if (sh) {
    const int K1 = g.sh_coeffs() - 1;
    const std::vector<int> so = offsets_of(*sh, shnames);
    const std::size_t srow = sh->row_bytes();
    const auto& sdata = data_of(*sh);
    for (std::uint64_t i = 0; i < N; ++i) {
      const unsigned char* s = sdata.data() + i * srow;
      for (int j = 0; j < 3 * K1; ++j) {
        const unsigned b = s[so[j]];
        const float n = b == 0 ? 0.0f : b == 255 ? 1.0f : (static_cast<float>(b) + 0.5f) / 256.0f;
        // f_rest_j is channel-major (j = c·K1 + k − 1); the scene is coefficient-major.
        const int ch = j / K1, k = j % K1 + 1;
        g.sh(static_cast<Eigen::Index>(i), 3 * k + ch) = (n - 0.5f) * 8.0f;
      }
    }
  }
  if (report) report->read = N;
  check_values(g, options, report, path);
  return g;
}

std::vector<Eigen::Index> write_compressed_ply(const fs::path& path, const Gaussians& g) {
  check_consistent(path, g);
  const Eigen::Index N = g.size();
  // Morton order over the finite means' bounding box.
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(0.0f), hi = Eigen::Vector3f::Constant(0.0f);
  bool any = false;
  for (Eigen::Index i = 0; i < N; ++i) {
    const Eigen::Vector3f p = g.means.row(i).transpose();
    if (!p.allFinite()) continue;
    lo = any ? lo.cwiseMin(p).eval() : p;
    hi = any ? hi.cwiseMax(p).eval() : p;
    any = true;
  }
  std::vector<std::uint32_t> code(static_cast<std::size_t>(N), 0);
  for (Eigen::Index i = 0; i < N; ++i) {
    std::uint32_t c = 0;
    for (int a = 0; a < 3; ++a) {
      const float ext = hi(a) - lo(a);
      const float t = ext > 0.0f ? (g.means(i, a) - lo(a)) / ext : 0.0f;
      c |= spread10(static_cast<std::uint32_t>(std::clamp(std::isnan(t) ? 0.0f : t, 0.0f, 1.0f) * 1023.0f)) << (2 - a);
    }
    code[static_cast<std::size_t>(i)] = c;
  }
  std::vector<Eigen::Index> order(static_cast<std::size_t>(N));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    return code[static_cast<std::size_t>(a)] < code[static_cast<std::size_t>(b)];
  });

  const int K1 = g.sh_coeffs() - 1;
  const Eigen::Index chunks = (N + kChunk - 1) / kChunk;
  std::string header = "ply\nformat binary_little_endian 1.0\n";
  for (const auto& c : g.comments) header += "comment " + c + "\n";
  header += "element chunk " + std::to_string(chunks) + "\n";
  for (const char* p : kChunkProps) header += std::string("property float ") + p + "\n";
  header += "element vertex " + std::to_string(N) + "\n";
  for (const char* p : kVertexProps) header += std::string("property uint ") + p + "\n";
  if (K1 > 0) {
    header += "element sh " + std::to_string(N) + "\n";
    for (int j = 0; j < 3 * K1; ++j) header += "property uchar f_rest_" + std::to_string(j) + "\n";
  }
  header += "end_header\n";

  std::vector<float> bounds(static_cast<std::size_t>(chunks) * 18);
  std::vector<std::uint32_t> words(static_cast<std::size_t>(N) * 4);
  std::vector<unsigned char> shbytes(static_cast<std::size_t>(N) * 3 * K1);
  const float half_root2 = std::sqrt(2.0f) * 0.5f;
  for (Eigen::Index ch = 0; ch < chunks; ++ch) {
    const Eigen::Index begin = ch * kChunk, end = std::min<Eigen::Index>(N, begin + kChunk);
    float* b = bounds.data() + ch * 18;
    auto colour = [&](Eigen::Index i, int a) { return kShC0 * g.sh(i, a) + 0.5f; };
    for (int a = 0; a < 3; ++a) {
      float pmin = INFINITY, pmax = -INFINITY, smin = INFINITY, smax = -INFINITY, cmin = INFINITY, cmax = -INFINITY;
      for (Eigen::Index r = begin; r < end; ++r) {
        const Eigen::Index i = order[static_cast<std::size_t>(r)];
        pmin = std::min(pmin, g.means(i, a)), pmax = std::max(pmax, g.means(i, a));
        smin = std::min(smin, g.log_scales(i, a)), smax = std::max(smax, g.log_scales(i, a));
        cmin = std::min(cmin, colour(i, a)), cmax = std::max(cmax, colour(i, a));
      }
      // Log-scales of ±inf (a flat Gaussian) would make the bounds useless: clamped to ±20 as the
      // format's writer does (exp(−20) = 2e-9 of a scene unit).
      b[a] = pmin, b[3 + a] = pmax;
      b[6 + a] = std::clamp(smin, -20.0f, 20.0f), b[9 + a] = std::clamp(smax, -20.0f, 20.0f);
      b[12 + a] = cmin, b[15 + a] = cmax;
    }
    for (Eigen::Index r = begin; r < end; ++r) {
      const Eigen::Index i = order[static_cast<std::size_t>(r)];
      std::uint32_t* w = words.data() + r * 4;
      w[0] = pack_unorm(normalize(g.means(i, 0), b[0], b[3]), 11) << 21 |
             pack_unorm(normalize(g.means(i, 1), b[1], b[4]), 10) << 11 |
             pack_unorm(normalize(g.means(i, 2), b[2], b[5]), 11);
      Eigen::Vector4f q = g.rotations.row(i).transpose();
      q /= q.norm();
      int largest = 0;
      for (int k = 1; k < 4; ++k)
        if (std::abs(q(k)) > std::abs(q(largest))) largest = k;
      if (q(largest) < 0) q = -q;
      std::uint32_t rw = static_cast<std::uint32_t>(largest);
      for (int k = 0; k < 4; ++k)
        if (k != largest) rw = rw << 10 | pack_unorm(q(k) * half_root2 + 0.5f, 10);
      w[1] = rw;
      w[2] = pack_unorm(normalize(g.log_scales(i, 0), b[6], b[9]), 11) << 21 |
             pack_unorm(normalize(g.log_scales(i, 1), b[7], b[10]), 10) << 11 |
             pack_unorm(normalize(g.log_scales(i, 2), b[8], b[11]), 11);
      w[3] = pack_unorm(normalize(colour(i, 0), b[12], b[15]), 8) << 24 |
             pack_unorm(normalize(colour(i, 1), b[13], b[16]), 8) << 16 |
             pack_unorm(normalize(colour(i, 2), b[14], b[17]), 8) << 8 | pack_unorm(sigmoid(g.opacity_logits(i)), 8);
      unsigned char* s = shbytes.data() + r * 3 * K1;
      for (int j = 0; j < 3 * K1; ++j) {
        const int chn = j / K1, k = j % K1 + 1;
        const float n = g.sh(i, 3 * k + chn) / 8.0f + 0.5f;
        s[j] = static_cast<unsigned char>(std::clamp(std::trunc(n * 256.0f), 0.0f, 255.0f));
      }
    }
  }
  AtomicFile file(path);
  auto& out = file.stream();
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  std::vector<unsigned char> buf(std::max(bounds.size(), words.size()) * 4);
  for (std::size_t k = 0; k < bounds.size(); ++k)
    ply_store_value(buf.data() + 4 * k, PlyType::Float32, bounds[k], !kLittle);
  out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(bounds.size() * 4));
  for (std::size_t k = 0; k < words.size(); ++k)
    ply_store_value(buf.data() + 4 * k, PlyType::UInt32, words[k], !kLittle);
  out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(words.size() * 4));
  out.write(reinterpret_cast<const char*>(shbytes.data()), static_cast<std::streamsize>(shbytes.size()));
  file.commit();
  return order;
}

}  // namespace sd::detail
