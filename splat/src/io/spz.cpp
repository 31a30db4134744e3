// Niantic SPZ ([spz]): a 16-byte header (magic "NGSP", version, point count, SH degree,
// fractional bits, flags) and six arrays — positions, alphas, colours, scales, rotations, SH —
// gzip-compressed as one stream (versions 2 and 3), or a 32-byte plain header, a table of
// contents and one zstd frame per array (version 4). Per Gaussian:
//   position  3 × 24-bit signed fixed point, 2^−fractional_bits units
//   alpha     u8 = sigmoid(logit)·255            colour  u8 = (f_dc·0.15 + 0.5)·255
//   scale     u8 = (log-scale + 10)·16
//   rotation  v2: x y z as u8 = (q + 1)·127.5 with w ≥ 0 recovered; v3+: 2 bits index (x y z w
//             order) of the largest |component|, then the other three as sign bit + 9-bit
//             magnitude |q|/√½·511, the first in the highest bits
//   SH        u8 = q·128 + 128 per coefficient, channels innermost, bands above 0 only
// Stored in the RUB frame (x right, y up, z back); the PLY frame is RDF, so y and z flip (and
// with them the quaternion's y, z and each SH basis function's parity). Flag bit 0 marks
// mip-splatting ("antialiased"); it maps to the PLY comment "SplatRenderMode: mip".
#include <sd/core/file.h>
#include <sd/core/memory.h>
#include <sd/splat/scene_io.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "scene_io_internal.h"

namespace sd::detail {
namespace fs = std::filesystem;

namespace {

constexpr std::uint32_t kMagic = 0x5053474e;  // "NGSP" little-endian
constexpr float kColourScale = 0.15f;
constexpr std::uint64_t kMaxFile = 0xffffffffu;  // zlib counts input in 32 bits
// Sign of each SH coefficient (bands 1–3, in the reference's basis order) under (x, y, z) →
// (x, −y, −z): the parity of its basis function in y and z.
constexpr float kFlipSh[15] = {-1, -1, 1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1, 1};

std::uint32_t le32(const unsigned char* p) {
  return p[0] | p[1] << 8 | p[2] << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
std::uint64_t le64(const unsigned char* p) { return le32(p) | static_cast<std::uint64_t>(le32(p + 4)) << 32; }
void put32(std::vector<unsigned char>& o, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) o.push_back(static_cast<unsigned char>(v >> (8 * k)));
}
void put64(std::vector<unsigned char>& o, std::uint64_t v) {
  put32(o, static_cast<std::uint32_t>(v)), put32(o, static_cast<std::uint32_t>(v >> 32));
}

struct Header {
  std::uint32_t version = 0, points = 0;
  int sh_degree = 0, fractional_bits = 0, flags = 0;
};

// The six array sizes in bytes for a header (rotations 3 or 4 bytes).
std::array<std::uint64_t, 6> array_bytes(const Header& h) {
  const std::uint64_t n = h.points, K1 = static_cast<std::uint64_t>((h.sh_degree + 1) * (h.sh_degree + 1) - 1);
  return {n * 9, n, n * 3, n * 3, n * (h.version >= 3 ? 4 : 3), n * K1 * 3};
}

void check_header(const Header& h, const fs::path& path) {
  if (h.version < 2 || h.version > 4)
    fail(path, "SPZ version " + std::to_string(h.version) + " is not read (versions 2, 3 and 4 are)");
  if (h.sh_degree > 3) fail(path, "SPZ SH degree " + std::to_string(h.sh_degree) + " is not supported (0..3)");
  if (h.fractional_bits > 23)
    fail(path, "SPZ fractional bits " + std::to_string(h.fractional_bits) + " out of range (0..23)");
}

Header parse_header(const unsigned char* p, const fs::path& path) {
  if (le32(p) != kMagic) fail(path, "not an SPZ file (missing 'NGSP' magic)");
  Header h;
  h.version = le32(p + 4), h.points = le32(p + 8);
  h.sh_degree = p[12], h.fractional_bits = p[13], h.flags = p[14];
  check_header(h, path);
  return h;
}

// Inflates a gzip stream, stopping with an error past `limit` bytes (the size the header allows).
std::vector<unsigned char> gunzip(const std::vector<unsigned char>& in, std::uint64_t limit, const fs::path& path,
                                  std::size_t first = 0) {
  z_stream z{};
  if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK) throw IoError(path.string() + ": zlib init failed");
  std::vector<unsigned char> out;
  const std::size_t want = first ? first : static_cast<std::size_t>(limit);
  out.resize(std::min<std::size_t>(want, std::max<std::size_t>(in.size() * 4, 1 << 16)));
  z.next_in = const_cast<Bytef*>(in.data());
  z.avail_in = static_cast<uInt>(in.size());
  std::size_t have = 0;
  int rc = Z_OK;
  while (true) {
    if (have == out.size()) {
      if (first && have >= first) break;
      if (out.size() >= limit) {
        // One more byte would exceed what the header allows: look whether the stream ends here.
        unsigned char probe;
        z.next_out = &probe, z.avail_out = 1;
        rc = inflate(&z, Z_NO_FLUSH);
        if (rc == Z_STREAM_END && z.avail_out == 1) break;
        inflateEnd(&z);
        fail(path, "SPZ data is longer than its header says");
      }
      out.resize(std::min<std::uint64_t>(limit, out.size() * 2));
    }
    z.next_out = out.data() + have;
    z.avail_out = static_cast<uInt>(out.size() - have);
    rc = inflate(&z, Z_NO_FLUSH);
    have = out.size() - z.avail_out;
    if (rc == Z_STREAM_END) break;
    if (rc != Z_OK) {
      inflateEnd(&z);
      fail(path, "SPZ gzip stream is corrupt or truncated (zlib: " + std::string(z.msg ? z.msg : "error") + ")");
    }
  }
  inflateEnd(&z);
  out.resize(have);
  return out;
}

// A valid but enormous scene is refused before its streams decode: the arrays and the Gaussians
// they become are held at once.
void check_spz_memory(const Header& h, const std::array<std::uint64_t, 6>& sizes, const fs::path& path) {
  double need = static_cast<double>(h.points) * 4.0 * (11.0 + 3.0 * (h.sh_degree + 1) * (h.sh_degree + 1));
  for (auto b : sizes) need += static_cast<double>(b);
  check_memory(need, path.string() + ": a scene of " + std::to_string(h.points) + " Gaussians");
}

// Decompresses one zstd frame of `csize` bytes that must give exactly `usize` bytes, growing the
// output as data really decodes: a table of contents that lies about a garbage stream costs no
// more memory than the stream's own bytes before zstd refuses it.
std::vector<unsigned char> unzstd(const unsigned char* src, std::size_t csize, std::uint64_t usize, int stream,
                                  const fs::path& path) {
  const unsigned long long claimed = ZSTD_getFrameContentSize(src, csize);
  if (claimed == ZSTD_CONTENTSIZE_ERROR)
    fail(path, "SPZ stream " + std::to_string(stream) + " is corrupt (not a zstd frame)");
  if (claimed != ZSTD_CONTENTSIZE_UNKNOWN && claimed != usize)
    fail(path, "SPZ stream " + std::to_string(stream) + " decodes to " + std::to_string(claimed) +
                   " bytes, its table of contents says " + std::to_string(usize));
  std::unique_ptr<ZSTD_DCtx, std::size_t (*)(ZSTD_DCtx*)> ctx(ZSTD_createDCtx(), ZSTD_freeDCtx);
  if (!ctx) throw IoError(path.string() + ": zstd init failed");
  std::vector<unsigned char> out;
  ZSTD_inBuffer in{src, csize, 0};
  std::size_t have = 0;
  while (true) {
    if (have == out.size()) {
      if (have == usize) break;
      out.resize(static_cast<std::size_t>(std::min<std::uint64_t>(usize, std::max<std::uint64_t>(2 * have, 1 << 16))));
    }
    ZSTD_outBuffer o{out.data(), out.size(), have};
    const std::size_t rc = ZSTD_decompressStream(ctx.get(), &o, &in);
    have = o.pos;
    if (ZSTD_isError(rc))
      fail(path, "SPZ stream " + std::to_string(stream) + " is corrupt (zstd: " + ZSTD_getErrorName(rc) + ")");
    if (rc == 0) break;                              // the frame is complete
    if (in.pos == in.size && o.pos < o.size) break;  // input ran out mid-frame
  }
  if (have != usize || in.pos != in.size)
    fail(path, "SPZ stream " + std::to_string(stream) + " is corrupt (zstd: it gives " + std::to_string(have) +
                   " bytes, the table of contents says " + std::to_string(usize) + ")");
  return out;
}

}  // namespace

Gaussians read_spz(const fs::path& path, const ReadOptions& options, ReadStats* report) {
  const std::vector<unsigned char> file = read_whole_file(path, kMaxFile);
  if (file.size() < 16) fail(path, "too short for an SPZ file");
  Header h;
  std::array<std::vector<unsigned char>, 6> arrays;
  const bool gz = file[0] == 0x1f && file[1] == 0x8b;
  if (gz) {  // versions 2–3: the header sits at the start of the inflated stream
    const std::vector<unsigned char> head = gunzip(file, 16, path, 16);
    if (head.size() < 16) fail(path, "SPZ stream ends inside its header");
    h = parse_header(head.data(), path);
    if (h.version == 4) fail(path, "SPZ version 4 must not be gzip-wrapped");
    const auto sizes = array_bytes(h);
    check_spz_memory(h, sizes, path);
    std::uint64_t total = 16;
    for (auto s : sizes) total += s;
    // deflate expands at most ~1032:1: a header claiming more than that is refused unread.
    if (total > file.size() * 1100 + 4096)
      fail(path, "SPZ header claims " + std::to_string(h.points) + " Gaussians, more than " +
                     std::to_string(file.size()) + " bytes can hold");
    const std::vector<unsigned char> all = gunzip(file, total + (std::uint64_t(1) << 20), path);
    if (all.size() < total)
      fail(path, "truncated: SPZ data has " + std::to_string(all.size()) + " bytes, its header needs " +
                     std::to_string(total));
    std::size_t at = 16;
    for (int k = 0; k < 6; ++k) {
      arrays[k].assign(all.begin() + static_cast<std::ptrdiff_t>(at),
                       all.begin() + static_cast<std::ptrdiff_t>(at + sizes[k]));
      at += sizes[k];
    }
  } else {  // version 4: plain header, table of contents, zstd frames
    if (file.size() < 32) fail(path, "too short for an SPZ version 4 file");
    h = parse_header(file.data(), path);
    if (h.version != 4) fail(path, "SPZ version " + std::to_string(h.version) + " must be gzip-compressed");
    const int streams = file[15];
    const std::uint64_t toc = le32(file.data() + 16);
    const auto sizes = array_bytes(h);
    check_spz_memory(h, sizes, path);
    const int expected = h.sh_degree > 0 ? 6 : 5;
    if (streams != expected)
      fail(path, "SPZ has " + std::to_string(streams) + " streams, its SH degree needs " + std::to_string(expected));
    if (toc < 32 || toc + 16 * static_cast<std::uint64_t>(streams) > file.size())
      fail(path, "SPZ table of contents lies outside the file");
    if (static_cast<std::uint64_t>(h.points) * 9 > file.size() * 1024)
      fail(path, "SPZ header claims " + std::to_string(h.points) + " Gaussians, more than " +
                     std::to_string(file.size()) + " bytes can hold");
    if (h.flags & 2) {  // extension records between the header and the table of contents
      std::uint64_t at = 32;
      while (at + 8 <= toc) {
        const std::uint32_t type = le32(file.data() + at), len = le32(file.data() + at + 4);
        if (at + 8 + len > toc) fail(path, "SPZ extension record overruns the table of contents");
        if (type == 0xadbe0003u && len >= 4) {  // the stored coordinate system
          const std::uint32_t cs = le32(file.data() + at + 8);
          if (cs != 0 && cs != 4)  // unspecified or RUB: the default, handled below
            fail(path, "SPZ coordinate-system extension " + std::to_string(cs) + " is not supported (RUB only)");
        }
        at += 8 + len;
      }
    }
    std::uint64_t at = toc + 16 * static_cast<std::uint64_t>(streams);
    for (int k = 0; k < streams; ++k) {
      const std::uint64_t csize = le64(file.data() + toc + 16 * k), usize = le64(file.data() + toc + 16 * k + 8);
      if (usize != sizes[k])
        fail(path, "SPZ stream " + std::to_string(k) + " holds " + std::to_string(usize) + " bytes, the header needs " +
                       std::to_string(sizes[k]));
      if (csize > file.size() - at)
        fail(path, "truncated: SPZ stream " + std::to_string(k) + " runs past the end of the file");
      arrays[k] = unzstd(file.data() + at, static_cast<std::size_t>(csize), usize, k, path);
      at += csize;
    }
  }

  const Eigen::Index N = h.points;
  Gaussians g;
  g.allocate(N, h.sh_degree);
  if (h.flags & 1) g.comments.push_back("SplatRenderMode: mip");
  const float unit = 1.0f / static_cast<float>(1u << h.fractional_bits);
  const float flip[3] = {1.0f, -1.0f, -1.0f};  // RUB → RDF
  const int K1 = g.sh_coeffs() - 1;
  for (Eigen::Index i = 0; i < N; ++i) {
    for (int a = 0; a < 3; ++a) {
      const unsigned char* p = arrays[0].data() + 9 * i + 3 * a;
      std::int32_t f = p[0] | p[1] << 8 | p[2] << 16;
      if (f & 0x800000) f -= 0x1000000;
      g.means(i, a) = flip[a] * static_cast<float>(f) * unit;
      g.sh(i, a) = (arrays[2][3 * i + a] / 255.0f - 0.5f) / kColourScale;
      g.log_scales(i, a) = arrays[3][3 * i + a] / 16.0f - 10.0f;
    }
    const float alpha = arrays[1][i] / 255.0f;
    g.opacity_logits(i) = std::log(alpha / (1.0f - alpha));  // ±inf at 0 and 255, opacity exactly 0 / 1
    float q[4];                                              // x y z w
    if (h.version >= 3) {
      std::uint32_t v = le32(arrays[4].data() + 4 * i);
      const int largest = static_cast<int>(v >> 30);
      float sum = 0.0f;
      for (int k = 3; k >= 0; --k) {
        if (k == largest) continue;
        const float m = static_cast<float>(v & 511u) / 511.0f * 0.70710678118654752f;
        q[k] = (v >> 9) & 1u ? -m : m;
        sum += m * m;
        v >>= 10;
      }
      q[largest] = std::sqrt(std::max(0.0f, 1.0f - sum));
    } else {
      const unsigned char* r = arrays[4].data() + 3 * i;
      for (int k = 0; k < 3; ++k) q[k] = r[k] / 127.5f - 1.0f;
      q[3] = std::sqrt(std::max(0.0f, 1.0f - q[0] * q[0] - q[1] * q[1] - q[2] * q[2]));
    }
    // (w, x, y, z) with y and z flipped: the same rotation seen in the RDF frame.
    g.rotations(i, 0) = q[3], g.rotations(i, 1) = q[0], g.rotations(i, 2) = -q[1], g.rotations(i, 3) = -q[2];
    const unsigned char* s = arrays[5].data() + static_cast<std::size_t>(i) * 3 * K1;
    for (int k = 0; k < K1; ++k)
      for (int c = 0; c < 3; ++c)
        g.sh(i, 3 * (k + 1) + c) = kFlipSh[k] * (static_cast<float>(s[3 * k + c]) - 128.0f) / 128.0f;
  }
  if (report) report->read = static_cast<std::size_t>(N);
  check_values(g, options, report, path);
  return g;
}

void write_spz(const fs::path& path, const Gaussians& g, int version) {
  check_consistent(path, g);
  if (version < 2 || version > 4)
    fail(path, "SPZ version " + std::to_string(version) + " cannot be written (2, 3 or 4)");
  if (g.size() > 0x7fffffff) fail(path, "too many Gaussians for SPZ");
  Header h;
  h.version = static_cast<std::uint32_t>(version);
  h.points = static_cast<std::uint32_t>(g.size());
  h.sh_degree = g.sh_degree;
  h.flags = marked_mip_splatting(g) ? 1 : 0;
  // 12 fractional bits (1/4096 units, the format's default) unless the scene reaches past the
  // ±2^11 that leaves in 24 bits: then fewer, so nothing is clipped.
  float reach = 0.0f;
  for (Eigen::Index i = 0; i < g.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (std::isfinite(g.means(i, a))) reach = std::max(reach, std::abs(g.means(i, a)));
  h.fractional_bits = 12;
  while (h.fractional_bits > 0 && reach * static_cast<float>(1u << h.fractional_bits) >= 8388607.0f)
    --h.fractional_bits;
  if (reach * static_cast<float>(1u << h.fractional_bits) >= 8388607.0f)
    fail(path, "scene reaches " + std::to_string(reach) + " units from the origin, past SPZ's 24-bit positions");
  const auto sizes = array_bytes(h);
  std::array<std::vector<unsigned char>, 6> arrays;
  for (int k = 0; k < 6; ++k) arrays[k].resize(static_cast<std::size_t>(sizes[k]));
  auto u8 = [](float v) {
    return static_cast<unsigned char>(std::clamp(std::round(std::isnan(v) ? 0.0f : v), 0.0f, 255.0f));
  };
  const float scale = static_cast<float>(1u << h.fractional_bits);
  const float flip[3] = {1.0f, -1.0f, -1.0f};  // RDF → RUB
  const int K1 = g.sh_coeffs() - 1;
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const std::int32_t f = static_cast<std::int32_t>(std::round(flip[a] * g.means(i, a) * scale));
      unsigned char* p = arrays[0].data() + 9 * i + 3 * a;
      p[0] = static_cast<unsigned char>(f), p[1] = static_cast<unsigned char>(f >> 8),
      p[2] = static_cast<unsigned char>(f >> 16);
      arrays[2][3 * i + a] = u8(g.sh(i, a) * (kColourScale * 255.0f) + 127.5f);
      arrays[3][3 * i + a] = u8((g.log_scales(i, a) + 10.0f) * 16.0f);
    }
    arrays[1][i] = u8(sigmoid(g.opacity_logits(i)) * 255.0f);
    Eigen::Vector4f wxyz = g.rotations.row(i).transpose();
    wxyz /= wxyz.norm();
    const float q[4] = {wxyz(1), -wxyz(2), -wxyz(3), wxyz(0)};  // x y z w in RUB
    if (version >= 3) {
      int largest = 0;
      for (int k = 1; k < 4; ++k)
        if (std::abs(q[k]) > std::abs(q[largest])) largest = k;
      const bool negate = q[largest] < 0;
      std::uint32_t v = static_cast<std::uint32_t>(largest);
      for (int k = 0; k < 4; ++k) {
        if (k == largest) continue;
        const std::uint32_t sign = (q[k] < 0) != negate;
        const std::uint32_t mag =
            static_cast<std::uint32_t>(std::min(511.0f, 511.0f * std::abs(q[k]) / 0.70710678118654752f + 0.5f));
        v = v << 10 | sign << 9 | mag;
      }
      for (int b = 0; b < 4; ++b) arrays[4][4 * i + b] = static_cast<unsigned char>(v >> (8 * b));
    } else {
      const float s = q[3] < 0 ? -1.0f : 1.0f;
      for (int k = 0; k < 3; ++k) arrays[4][3 * i + k] = u8((s * q[k] + 1.0f) * 127.5f);
    }
    // SH: 8 bits with the format's usual bucketing (5 bits for band 1, 4 above), so the arrays
    // compress as its other writers' do.
    unsigned char* s = arrays[5].data() + static_cast<std::size_t>(i) * 3 * K1;
    for (int k = 0; k < K1; ++k)
      for (int c = 0; c < 3; ++c) {
        const int bucket = k < 3 ? 8 : 16;
        int v = static_cast<int>(std::round(kFlipSh[k] * g.sh(i, 3 * (k + 1) + c) * 128.0f) + 128.0f);
        v = (v + bucket / 2) / bucket * bucket;
        s[3 * k + c] = static_cast<unsigned char>(std::clamp(v, 0, 255));
      }
  }

  std::vector<unsigned char> out;
  if (version <= 3) {
    std::vector<unsigned char> raw;
    put32(raw, kMagic), put32(raw, h.version), put32(raw, h.points);
    raw.push_back(static_cast<unsigned char>(h.sh_degree)),
        raw.push_back(static_cast<unsigned char>(h.fractional_bits));
    raw.push_back(static_cast<unsigned char>(h.flags)), raw.push_back(0);
    for (const auto& a : arrays) raw.insert(raw.end(), a.begin(), a.end());
    z_stream z{};
    if (deflateInit2(&z, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 9, Z_DEFAULT_STRATEGY) != Z_OK)
      throw IoError(path.string() + ": zlib init failed");
    out.resize(deflateBound(&z, static_cast<uLong>(raw.size())) + 64);
    z.next_in = raw.data(), z.avail_in = static_cast<uInt>(raw.size());
    z.next_out = out.data(), z.avail_out = static_cast<uInt>(out.size());
    const int rc = deflate(&z, Z_FINISH);
    out.resize(out.size() - z.avail_out);
    deflateEnd(&z);
    if (rc != Z_STREAM_END) throw IoError(path.string() + ": gzip compression failed");
  } else {
    const int streams = h.sh_degree > 0 ? 6 : 5;
    put32(out, kMagic), put32(out, h.version), put32(out, h.points);
    out.push_back(static_cast<unsigned char>(h.sh_degree)),
        out.push_back(static_cast<unsigned char>(h.fractional_bits));
    out.push_back(static_cast<unsigned char>(h.flags)), out.push_back(static_cast<unsigned char>(streams));
    put32(out, 32);
    out.resize(32, 0);
    std::vector<std::vector<unsigned char>> frames;
    for (int k = 0; k < streams; ++k) {
      std::vector<unsigned char> f(ZSTD_compressBound(arrays[k].size()));
      const std::size_t n = ZSTD_compress(f.data(), f.size(), arrays[k].data(), arrays[k].size(), 12);
      if (ZSTD_isError(n)) throw IoError(path.string() + ": zstd compression failed: " + ZSTD_getErrorName(n));
      f.resize(n);
      put64(out, n), put64(out, arrays[k].size());
      frames.push_back(std::move(f));
    }
    for (const auto& f : frames) out.insert(out.end(), f.begin(), f.end());
  }
  AtomicFile file(path);
  file.stream().write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size()));
  file.commit();
}

}  // namespace sd::detail
