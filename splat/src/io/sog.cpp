// PlayCanvas SOG ([splat-transform], version 2 of its meta.json): the Gaussians as WebP images,
// one pixel per Gaussian in row-major order, described by meta.json; bundled as a zip (`.sog`) or
// unbundled (meta.json beside the images). In the PLY frame. Per Gaussian:
//   means     means_l / means_u: 16 bits per axis (low byte, high byte) of u, with
//             v = min + (max − min)·u/65535 and the position sign(v)·(e^|v| − 1)
//   quats     r g b = the three smaller components c as (c·√2 + 1)/2·255 in (w, x, y, z) order
//             skipping the largest, whose index is a − 252 (it is √(1 − Σ others²), positive)
//   scales    r g b index a 256-entry codebook of log-scales
//   sh0       r g b index a codebook of f_dc; a is the opacity sigmoid(logit)·255
//   shN       optional: labels (16 bits, r | g << 8) index a palette of `count` entries, each
//             a run of (degree+1)² − 1 pixels in shN_centroids (64 entries per row) whose r g b
//             index a codebook of the SH coefficients of bands 1..degree
#include <sd/core/file.h>
#include <sd/core/memory.h>
#include <sd/splat/scene_io.h>
#include <webp/decode.h>
#include <zip.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <tuple>

#include "scene_io_internal.h"

namespace sd::detail {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr std::uint64_t kMaxEntry = std::uint64_t(1) << 31;  // one image or meta.json

// The files of one SOG scene: from a zip or from meta.json's folder.
class SogSource {
 public:
  explicit SogSource(const fs::path& path) : path_(path) {
    if (path.filename() == "meta.json") {
      dir_ = path.parent_path();
      return;
    }
    archive_bytes_ = check_input_file(path);
    int err = 0;
    zip_ = zip_open(path.string().c_str(), ZIP_RDONLY, &err);
    if (!zip_) {
      zip_error_t ze;
      zip_error_init_with_code(&ze, err);
      const std::string msg = zip_error_strerror(&ze);
      zip_error_fini(&ze);
      fail(path, "not a readable SOG zip (" + msg + ")");
    }
  }
  ~SogSource() {
    if (zip_) zip_discard(zip_);
  }
  SogSource(const SogSource&) = delete;
  SogSource& operator=(const SogSource&) = delete;

  /// The bytes of entry `name`, of at most `max_bytes`. A zip entry's claimed size is checked
  /// against what its compressed bytes can hold (stored: the same; deflate: at most 1032:1) and
  /// the buffer grows as data really inflates, so a lying directory costs no more than the bytes
  /// the archive holds.
  std::vector<unsigned char> read(const std::string& name, std::uint64_t max_bytes = kMaxEntry) const {
    if (name.empty() || name.find("..") != std::string::npos || name.front() == '/')
      fail(path_, "SOG meta.json names an unsafe file '" + name + "'");
    if (!zip_) return read_whole_file(dir_ / name, max_bytes);
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat(zip_, name.c_str(), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE))
      fail(path_, "SOG archive lacks '" + name + "'");
    if (st.size > max_bytes)
      fail(path_, "SOG entry '" + name + "' is implausibly large (" + std::to_string(st.size) + " bytes)");
    if (st.valid & ZIP_STAT_COMP_SIZE) {
      if (st.comp_size > archive_bytes_)
        fail(path_, "SOG entry '" + name + "' claims " + std::to_string(st.comp_size) +
                        " compressed bytes, more than the " + std::to_string(archive_bytes_) + "-byte archive holds");
      const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
      if ((stored && st.size != st.comp_size) || st.size > 1032 * st.comp_size + 1024)
        fail(path_, "SOG entry '" + name + "' claims " + std::to_string(st.size) + " bytes from " +
                        std::to_string(st.comp_size) + " compressed, more than its compression can give");
    }
    std::unique_ptr<zip_file_t, int (*)(zip_file_t*)> f(zip_fopen(zip_, name.c_str(), 0), zip_fclose);
    if (!f) fail(path_, "cannot open SOG entry '" + name + "'");
    std::vector<unsigned char> data;
    std::size_t have = 0;
    while (have < st.size) {
      if (have == data.size())
        data.resize(
            static_cast<std::size_t>(std::min<std::uint64_t>(st.size, std::max<std::uint64_t>(2 * have, 1 << 16))));
      const zip_int64_t n = zip_fread(f.get(), data.data() + have, data.size() - have);
      if (n <= 0) fail(path_, "SOG entry '" + name + "' is truncated or corrupt");
      have += static_cast<std::size_t>(n);
    }
    data.resize(have);
    return data;
  }

 private:
  fs::path path_, dir_;
  zip_t* zip_ = nullptr;
  std::uint64_t archive_bytes_ = 0;
};

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgba;
};

// One image of the scene, read but not decoded: its size is known from the WebP header.
struct Encoded {
  std::string name;
  std::vector<unsigned char> bytes;
  int width = 0, height = 0;
  std::uint64_t decoded_bytes() const {
    return 4 * static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height);
  }
};

Encoded probe_webp(const SogSource& src, const std::string& name, std::uint64_t need, const fs::path& path) {
  Encoded e{name, src.read(name)};
  if (!WebPGetInfo(e.bytes.data(), e.bytes.size(), &e.width, &e.height))
    fail(path, "SOG image '" + name + "' is not a WebP image");
  const std::uint64_t pixels = static_cast<std::uint64_t>(e.width) * static_cast<std::uint64_t>(e.height);
  if (pixels < need)
    fail(path,
         "SOG image '" + name + "' has " + std::to_string(pixels) + " pixels for " + std::to_string(need) + " entries");
  // Before allocating from the header's size: no real SOG image compresses past a few hundred
  // pixels per byte, nor is it much larger than the entries it holds.
  if (pixels > (std::uint64_t(1) << 30) || pixels > 8192 * static_cast<std::uint64_t>(e.bytes.size()) + 65536 ||
      pixels > 4 * need + (std::uint64_t(1) << 20))
    fail(path, "SOG image '" + name + "' claims " + std::to_string(e.width) + "x" + std::to_string(e.height) +
                   " pixels, implausible for " + std::to_string(e.bytes.size()) + " bytes and " + std::to_string(need) +
                   " entries");
  return e;
}

Image decode_webp(const Encoded& e, const fs::path& path) {
  Image im{e.width, e.height, {}};
  im.rgba.resize(static_cast<std::size_t>(e.decoded_bytes()));
  if (!WebPDecodeRGBAInto(e.bytes.data(), e.bytes.size(), im.rgba.data(), im.rgba.size(), im.width * 4))
    fail(path, "SOG image '" + e.name + "' does not decode");
  return im;
}

std::vector<float> codebook(const json& section, const std::string& what, const fs::path& path) {
  if (!section.contains("codebook") || !section["codebook"].is_array() || section["codebook"].size() != 256)
    fail(path, "SOG meta.json: " + what + ".codebook must be 256 numbers");
  std::vector<float> out;
  for (const auto& v : section["codebook"]) {
    if (!v.is_number()) fail(path, "SOG meta.json: " + what + ".codebook holds a non-number");
    out.push_back(v.get<float>());
  }
  return out;
}

std::string file_of(const json& section, std::size_t k, const std::string& what, const fs::path& path) {
  if (!section.contains("files") || !section["files"].is_array() || section["files"].size() <= k ||
      !section["files"][k].is_string())
    fail(path, "SOG meta.json: " + what + ".files must list " + std::to_string(k + 1) + " image(s)");
  return section["files"][k].get<std::string>();
}

const json& section_of(const json& meta, const std::string& name, const fs::path& path) {
  if (!meta.contains(name) || !meta[name].is_object()) fail(path, "SOG meta.json lacks the '" + name + "' section");
  return meta[name];
}

}  // namespace

Gaussians read_sog(const fs::path& path, const ReadOptions& options, ReadStats* report) {
  SogSource src(path);
  const std::vector<unsigned char> text = src.read("meta.json", kMaxJsonBytes);
  json meta;
  try {
    meta = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    fail(path, std::string("SOG meta.json is not valid JSON: ") + e.what());
  }
  if (!meta.is_object()) fail(path, "SOG meta.json is not an object");
  if (!meta.contains("version"))
    fail(
        path,
        "SOG version 1 (meta.json without \"version\") is not read; re-save it with splat-transform: splat-transform " +
            path.filename().string() + " " + path.stem().string() + ".sog");
  if (!meta["version"].is_number_integer() || meta["version"].get<int>() != 2)
    fail(path, "SOG meta.json version " + meta["version"].dump() + " is not read (version 2 is)");
  if (!meta.contains("count") || !meta["count"].is_number_unsigned())
    fail(path, "SOG meta.json lacks a Gaussian count");
  const std::uint64_t N = meta["count"].get<std::uint64_t>();
  if (N > (std::uint64_t(1) << 30)) fail(path, "SOG count " + std::to_string(N) + " is implausible");

  const json& means = section_of(meta, "means", path);
  const json& scales = section_of(meta, "scales", path);
  const json& quats = section_of(meta, "quats", path);
  const json& sh0 = section_of(meta, "sh0", path);
  float mins[3], maxs[3];
  for (int a = 0; a < 3; ++a) {
    if (!means.contains("mins") || !means.contains("maxs") || !means["mins"].is_array() || !means["maxs"].is_array() ||
        means["mins"].size() != 3 || means["maxs"].size() != 3 || !means["mins"][a].is_number() ||
        !means["maxs"][a].is_number())
      fail(path, "SOG meta.json: means.mins / means.maxs must be three numbers each");
    mins[a] = means["mins"][a].get<float>(), maxs[a] = means["maxs"][a].get<float>();
  }
  const std::vector<float> scale_code = codebook(scales, "scales", path);
  const std::vector<float> dc_code = codebook(sh0, "sh0", path);
  int degree = 0, palette = 0;
  std::vector<float> sh_code;
  const json* shn = meta.contains("shN") ? &meta["shN"] : nullptr;
  if (shn) {
    if (!shn->is_object() || !shn->contains("bands") || !(*shn)["bands"].is_number_integer() ||
        !shn->contains("count") || !(*shn)["count"].is_number_integer())
      fail(path, "SOG meta.json: shN needs integer 'bands' and 'count'");
    degree = (*shn)["bands"].get<int>();
    palette = (*shn)["count"].get<int>();
    if (degree < 0 || degree > 3)
      fail(path, "SOG meta.json: shN.bands " + std::to_string(degree) + " out of range (0..3)");
    if (palette < 0 || palette > 65536)
      fail(path, "SOG meta.json: shN.count " + std::to_string(palette) + " out of range (0..65536)");
    if (degree > 0) sh_code = codebook(*shn, "shN", path);
  }

  std::vector<Encoded> encoded;
  for (const auto& [section, k, what] :
       {std::tuple{&means, 0, "means"}, std::tuple{&means, 1, "means"}, std::tuple{&quats, 0, "quats"},
        std::tuple{&scales, 0, "scales"}, std::tuple{&sh0, 0, "sh0"}})
    encoded.push_back(probe_webp(src, file_of(*section, static_cast<std::size_t>(k), what, path), N, path));
  // A valid but enormous scene is refused before any image decodes: the five images held at once,
  // the Gaussians they become, and the SH labels image (at least one pixel per Gaussian).
  {
    const std::uint64_t coeffs = static_cast<std::uint64_t>((degree + 1) * (degree + 1));
    double need = static_cast<double>(N) * static_cast<double>(4 * (11 + 3 * coeffs) + (degree > 0 ? 4 : 0));
    for (const Encoded& e : encoded) need += static_cast<double>(e.decoded_bytes());
    check_memory(need, path.string() + ": a scene of " + std::to_string(N) + " Gaussians");
  }
  const Image lo = decode_webp(encoded[0], path), hi = decode_webp(encoded[1], path);
  const Image qi = decode_webp(encoded[2], path), si = decode_webp(encoded[3], path);
  const Image ci = decode_webp(encoded[4], path);
  encoded.clear();

  Gaussians g;
  g.allocate(static_cast<Eigen::Index>(N), degree);
  const float root2 = std::sqrt(2.0f);
  for (std::uint64_t n = 0; n < N; ++n) {
    const auto i = static_cast<Eigen::Index>(n);
    const std::size_t o = 4 * n;
    for (int a = 0; a < 3; ++a) {
      const float u = static_cast<float>(lo.rgba[o + a] | hi.rgba[o + a] << 8) / 65535.0f;
      const float range = maxs[a] - mins[a];
      const float v = mins[a] + (range != 0.0f ? range : 1.0f) * u;
      const float e = std::exp(std::abs(v)) - 1.0f;
      g.means(i, a) = v < 0 ? -e : e;
      g.log_scales(i, a) = scale_code[si.rgba[o + a]];
      g.sh(i, a) = dc_code[ci.rgba[o + a]];
    }
    const float alpha = std::clamp(ci.rgba[o + 3] / 255.0f, 1e-6f, 1.0f - 1e-6f);
    g.opacity_logits(i) = std::log(alpha / (1.0f - alpha));
    const int tag = qi.rgba[o + 3];
    if (tag < 252)
      fail(path, "SOG quats image: Gaussian " + std::to_string(n) + " has an invalid largest-component tag " +
                     std::to_string(tag));
    const int largest = tag - 252;
    float q[4], sum = 0.0f;
    for (int k = 0, slot = 0; k < 4; ++k) {
      if (k == largest) continue;
      q[k] = (qi.rgba[o + slot++] / 255.0f * 2.0f - 1.0f) / root2;
      sum += q[k] * q[k];
    }
    q[largest] = std::sqrt(std::max(0.0f, 1.0f - sum));
    for (int k = 0; k < 4; ++k) g.rotations(i, k) = q[k];
  }
  if (degree > 0) {
    const int K1 = g.sh_coeffs() - 1;
    const Image centroids = decode_webp(
        probe_webp(src, file_of(*shn, 0, "shN", path), static_cast<std::uint64_t>(palette) * K1, path), path);
    const Image labels = decode_webp(probe_webp(src, file_of(*shn, 1, "shN", path), N, path), path);
    if (centroids.width != 64 * K1)
      fail(path, "SOG shN centroids image is " + std::to_string(centroids.width) + " wide, " + std::to_string(64 * K1) +
                     " expected for " + std::to_string(degree) + " bands");
    if (static_cast<std::int64_t>(centroids.height) * 64 < palette)
      fail(path, "SOG shN centroids image holds fewer than its " + std::to_string(palette) + " palette entries");
    for (std::uint64_t n = 0; n < N; ++n) {
      const auto i = static_cast<Eigen::Index>(n);
      const int label = labels.rgba[4 * n] | labels.rgba[4 * n + 1] << 8;
      if (label >= palette)
        fail(path, "SOG shN labels: Gaussian " + std::to_string(n) + " names palette entry " + std::to_string(label) +
                       " of " + std::to_string(palette));
      for (int k = 0; k < K1; ++k) {
        const std::size_t px = (static_cast<std::size_t>(label / 64) * centroids.width + (label % 64) * K1 + k) * 4;
        for (int c = 0; c < 3; ++c) g.sh(i, 3 * (k + 1) + c) = sh_code[centroids.rgba[px + c]];
      }
    }
  }
  if (report) report->read = static_cast<std::size_t>(N);
  check_values(g, options, report, path);
  return g;
}

}  // namespace sd::detail
