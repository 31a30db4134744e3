// Image files through OpenImageIO, which lives in a module loaded on first use (oiio_module.h):
// tools that never read or write an image do not pay for loading its libraries.
#include <dlfcn.h>
#include <fcntl.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <sstream>

#include "oiio_module.h"

namespace sd {
namespace fs = std::filesystem;

unsigned char quantize_u8(float v) {
  if (!(v > 0.0f)) return 0;  // also NaN
  if (v >= 1.0f) return 255;
  return static_cast<unsigned char>(std::lround(v * 255.0f));
}

namespace {
constexpr const char* kModuleName = "libsd_image_oiio.so";

// Where the module may be: $SD_IMAGE_MODULE alone when set, else next to the running executable
// (the build tree's bin/), in ../lib/splatdeform beside it (an installed tool), in the build tree,
// then under the configured install prefix (an application linking the installed libraries).
std::vector<fs::path> module_candidates() {
  std::vector<fs::path> out;
  if (const char* env = std::getenv("SD_IMAGE_MODULE"); env && *env) return {fs::path(env)};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    out.push_back(exe.parent_path() / kModuleName);
    out.push_back(exe.parent_path().parent_path() / "lib" / "splatdeform" / kModuleName);
  }
#ifdef SD_IMAGE_MODULE_FALLBACK
  out.emplace_back(SD_IMAGE_MODULE_FALLBACK);
#endif
#ifdef SD_IMAGE_MODULE_INSTALLED
  out.emplace_back(SD_IMAGE_MODULE_INSTALLED);
#endif
  return out;
}

// The module's table, loaded once; throws IoError naming `file` (the image at hand) and where it
// looked when the module is missing.
const image_module::Table& module(const fs::path& file) {
  static const image_module::Table* table = nullptr;
  static std::string failure;
  static std::once_flag once;
  std::call_once(once, [] {
    std::string looked;
    for (const fs::path& p : module_candidates()) {
      looked += (looked.empty() ? "" : ", ") + p.string();
      if (!fs::exists(p)) continue;
      void* handle = ::dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        const char* e = ::dlerror();
        failure = p.string() + ": cannot load the image module: " + (e ? e : "unknown error");
        return;
      }
      auto entry = reinterpret_cast<const image_module::Table* (*)()>(::dlsym(handle, "sd_image_module_table"));
      const image_module::Table* t = entry ? entry() : nullptr;
      if (!t || t->abi != image_module::kAbi) {
        failure = p.string() + ": not an image module of this build (rebuild the project)";
        return;
      }
      table = t;
      return;
    }
    failure = std::string("image files need the module ") + kModuleName + ", not found (looked at " + looked +
              "); rebuild the project or set SD_IMAGE_MODULE to its path";
  });
  if (!table) throw IoError(file.string() + ": " + failure);
  return *table;
}

// Image libraries print their own messages to stderr (libpng's "libpng error: IDAT: ..."), which
// the module's error text already holds: stderr goes to /dev/null while the module reads, so a
// tool's error stays one line. Reads are serialised (stderr is the process's).
class QuietStderr {
 public:
  QuietStderr() : lock_(mutex()) {
    std::fflush(stderr);
    saved_ = ::dup(2);
    const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (saved_ >= 0 && null >= 0) ::dup2(null, 2);
    if (null >= 0) ::close(null);
  }
  ~QuietStderr() {
    std::fflush(stderr);
    if (saved_ >= 0) ::dup2(saved_, 2), ::close(saved_);
  }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  int saved_ = -1;
};

// The module's error text in one line: its lines (libraries repeat themselves) once each, without
// those another line already contains, joined by "; ".
std::string one_line(const std::string& err) {
  std::vector<std::string> lines;
  std::string line;
  std::istringstream in(err);
  while (std::getline(in, line)) {
    const auto a = line.find_first_not_of(" \t\r"), b = line.find_last_not_of(" \t\r");
    if (a != std::string::npos) lines.push_back(line.substr(a, b - a + 1));
  }
  std::string out;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    bool redundant = false;
    for (std::size_t j = 0; j < lines.size() && !redundant; ++j)
      redundant = j != i && lines[j].find(lines[i]) != std::string::npos && (lines[j] != lines[i] || j < i);
    if (!redundant) out += (out.empty() ? "" : "; ") + lines[i];
  }
  return out;
}

[[noreturn]] void fail(image_module::Status s, const std::string& message) {
  if (s == image_module::kInvalidInput) throw InvalidInput(message);
  throw IoError(message);
}
}  // namespace

void read_image_size(const fs::path& path, int& width, int& height, int& channels) {
  check_input_file(path);
  std::string err;
  const image_module::Table& m = module(path);
  image_module::Status s;
  {
    const QuietStderr quiet;
    s = m.read_size(path.string(), width, height, channels, err);
  }
  if (s != image_module::kOk) fail(s, path.string() + ": " + one_line(err));
}

Image read_image(const fs::path& path) {
  check_input_file(path);
  Image img;
  std::string err;
  const image_module::Table& m = module(path);
  image_module::Status s;
  {
    const QuietStderr quiet;
    s = m.read(path.string(), 2.0e9, img, err);
  }
  if (s != image_module::kOk) fail(s, path.string() + ": " + one_line(err));
  return img;
}

void write_image(const fs::path& path, const Image& image, const std::vector<std::string>& channel_names) {
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
      image.data.size() != static_cast<size_t>(image.width) * image.height * image.channels)
    throw InvalidInput(path.string() + ": refusing to write an empty or inconsistent image");
  const std::string ext = lower_extension(path);
  const bool is_float = (ext == ".exr" || ext == ".hdr" || ext == ".tif" || ext == ".tiff");
  if (!channel_names.empty() && static_cast<int>(channel_names.size()) != image.channels)
    throw InvalidInput(path.string() + ": channel name count does not match the image");
  int alpha = -1;
  if (image.channels == 4 || !channel_names.empty()) {
    const std::vector<std::string> names =
        !channel_names.empty() ? channel_names : std::vector<std::string>{"R", "G", "B", "A"};
    auto it = std::find(names.begin(), names.end(), "A");
    if (it != names.end()) alpha = static_cast<int>(it - names.begin());
  }
  const image_module::Table& m = module(path);
  AtomicFile file(path);
  std::vector<unsigned char> quantized, encoded;
  if (!is_float) {
    quantized.resize(image.data.size());
    for (size_t i = 0; i < quantized.size(); ++i) quantized[i] = quantize_u8(image.data[i]);
  }
  std::string err;
  const void* pixels = is_float ? static_cast<const void*>(image.data.data()) : quantized.data();
  if (auto s = m.write(path.string(), file.temp_path().string(), image.width, image.height, image.channels, is_float,
                       pixels, channel_names, alpha, encoded, err);
      s != image_module::kOk)
    fail(s, path.string() + ": " + one_line(err));
  if (!encoded.empty()) {
    // Every byte through the checked stream: a full disk fails commit() naming the file.
    file.stream().write(reinterpret_cast<const char*>(encoded.data()), static_cast<std::streamsize>(encoded.size()));
  } else {
    // The writer wrote the temporary itself and may not have checked its writes: read it back whole.
    file.stream().close();
    Image back;
    image_module::Status s;
    {
      const QuietStderr quiet;
      s = m.read(file.temp_path().string(), 4.0e9, back, err);
    }
    if (s != image_module::kOk || back.width != image.width || back.height != image.height)
      throw IoError(path.string() + ": write failed (disk full?): " + one_line(err));
  }
  file.commit();
}

Image select_channels(const Image& image, int first, int count) {
  if (first < 0 || count <= 0 || first + count > image.channels)
    throw InvalidInput("select_channels: channel range out of bounds");
  Image out(image.width, image.height, count);
  const size_t n = static_cast<size_t>(image.width) * image.height;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < count; ++c) out.data[i * count + c] = image.data[i * image.channels + first + c];
  return out;
}

Image composite_over(const Image& image, const std::array<float, 3>& bg) {
  if (image.channels < 3) throw InvalidInput("composite_over: an RGB or RGBA image is needed");
  Image out(image.width, image.height, 3);
  const size_t n = static_cast<size_t>(image.width) * image.height;
  for (size_t i = 0; i < n; ++i) {
    const float a = image.channels == 4 ? image.data[4 * i + 3] : 1.0f;
    for (int c = 0; c < 3; ++c)
      out.data[3 * i + c] = image.data[i * image.channels + c] * a + bg[static_cast<size_t>(c)] * (1 - a);
  }
  return out;
}

Image side_by_side(const std::vector<Image>& panels, const std::vector<std::string>& labels) {
  if (panels.empty()) throw InvalidInput("side_by_side: no panels");
  const int gap = 8;
  int max_h = 0, total_w = gap;
  for (const Image& p : panels) {
    if (p.channels < 1) throw InvalidInput("side_by_side: empty panel");
    max_h = std::max(max_h, p.height);
    total_w += p.width + gap;
  }
  const int label_h = std::clamp(max_h / 14, 18, 48);
  const int height = label_h + max_h + gap;
  Image sheet(total_w, height, 3, 0.12f);
  int x0 = gap;
  for (const Image& p : panels) {
    for (int y = 0; y < p.height; ++y)
      for (int x = 0; x < p.width; ++x)
        for (int c = 0; c < 3; ++c) sheet.at(x0 + x, label_h + y, c) = p.at(x, y, p.channels >= 3 ? c : 0);
    x0 += p.width + gap;
  }
  // Labels: OIIO renders text through FreeType with a font file; skipped quietly without one.
  const char* font = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  if (fs::exists(font)) {
    const image_module::Table& m = module(font);
    x0 = gap;
    const float white[3] = {0.95f, 0.95f, 0.95f};
    for (size_t i = 0; i < panels.size(); ++i) {
      if (i < labels.size() && !labels[i].empty())
        m.render_text(sheet.data.data(), sheet.width, sheet.height, x0 + panels[i].width / 2, label_h - label_h / 4,
                      labels[i], static_cast<int>(label_h * 0.7), font, white);
      x0 += panels[i].width + gap;
    }
  }
  return sheet;
}

}  // namespace sd
