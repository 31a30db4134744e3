// The only translation unit that includes OpenImageIO (its headers are slow to compile).
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>

namespace sd {
namespace fs = std::filesystem;
using namespace OIIO;

unsigned char quantize_u8(float v) {
  if (!(v > 0.0f)) return 0;  // also NaN
  if (v >= 1.0f) return 255;
  return static_cast<unsigned char>(std::lround(v * 255.0f));
}

namespace {

std::unique_ptr<ImageInput> open_input(const fs::path& path) {
  if (!fs::exists(path)) throw IoError(path.string() + ": no such file");
  auto in = ImageInput::open(path.string());
  if (!in) {
    std::string err = OIIO::geterror();
    throw InvalidInput(path.string() + ": cannot read image: " + (err.empty() ? "unknown format" : err));
  }
  return in;
}
}  // namespace

void read_image_size(const fs::path& path, int& width, int& height, int& channels) {
  auto in = open_input(path);
  const ImageSpec& spec = in->spec();
  width = spec.width;
  height = spec.height;
  channels = spec.nchannels;
}

Image read_image(const fs::path& path) {
  auto in = open_input(path);
  const ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 ||
      static_cast<double>(spec.width) * spec.height * spec.nchannels > 2.0e9)
    throw InvalidInput(path.string() + ": unsupported image size");
  Image img(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, TypeDesc::FLOAT, img.data.data()))
    throw InvalidInput(path.string() + ": cannot decode image: " + in->geterror());
  in->close();
  return img;
}

void write_image(const fs::path& path, const Image& image, const std::vector<std::string>& channel_names) {
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
      image.data.size() != static_cast<size_t>(image.width) * image.height * image.channels)
    throw InvalidInput(path.string() + ": refusing to write an empty or inconsistent image");
  const std::string ext = lower_extension(path);
  const bool is_float = (ext == ".exr" || ext == ".hdr" || ext == ".tif" || ext == ".tiff");
  AtomicFile file(path, /*open_stream=*/false);
  auto out = ImageOutput::create(path.string());
  if (!out) throw IoError(path.string() + ": no writer for this extension");
  ImageSpec spec(image.width, image.height, image.channels, is_float ? TypeDesc::FLOAT : TypeDesc::UINT8);
  if (!channel_names.empty()) {
    if (static_cast<int>(channel_names.size()) != image.channels)
      throw InvalidInput(path.string() + ": channel name count does not match the image");
    spec.channelnames = channel_names;
  }
  if (image.channels == 4 || (!channel_names.empty() && std::find(channel_names.begin(), channel_names.end(), "A") != channel_names.end())) {
    auto it = std::find(spec.channelnames.begin(), spec.channelnames.end(), "A");
    spec.alpha_channel = it == spec.channelnames.end() ? -1 : static_cast<int>(it - spec.channelnames.begin());
  }
  if (is_float) spec.attribute("compression", "zip");
  if (!out->open(file.temp_path().string(), spec))
    throw IoError(path.string() + ": cannot open for writing: " + out->geterror());
  bool ok;
  if (is_float) {
    ok = out->write_image(TypeDesc::FLOAT, image.data.data());
  } else {
    std::vector<unsigned char> bytes(image.data.size());
    for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = quantize_u8(image.data[i]);
    ok = out->write_image(TypeDesc::UINT8, bytes.data());
  }
  if (!ok) throw IoError(path.string() + ": write failed: " + out->geterror());
  if (!out->close()) throw IoError(path.string() + ": close failed: " + out->geterror());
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
    for (int c = 0; c < 3; ++c) out.data[3 * i + c] = image.data[i * image.channels + c] * a + bg[static_cast<size_t>(c)] * (1 - a);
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
        for (int c = 0; c < 3; ++c)
          sheet.at(x0 + x, label_h + y, c) = p.at(x, y, p.channels >= 3 ? c : 0);
    x0 += p.width + gap;
  }
  // Labels: OIIO renders text through FreeType with a font file; skipped quietly without one.
  const char* font = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  if (fs::exists(font)) {
    ImageBuf buf(ImageSpec(sheet.width, sheet.height, 3, TypeDesc::FLOAT), sheet.data.data());
    x0 = gap;
    const float white[3] = {0.95f, 0.95f, 0.95f};
    for (size_t i = 0; i < panels.size(); ++i) {
      if (i < labels.size() && !labels[i].empty())
        ImageBufAlgo::render_text(buf, x0 + panels[i].width / 2, label_h - label_h / 4, labels[i],
                                  static_cast<int>(label_h * 0.7), font, white,
                                  ImageBufAlgo::TextAlignX::Center, ImageBufAlgo::TextAlignY::Baseline);
      x0 += panels[i].width + gap;
    }
    OIIO::geterror();  // clear any text-rendering message; labels are cosmetic
  }
  return sheet;
}

}  // namespace sd
