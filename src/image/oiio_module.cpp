// The only translation unit that includes OpenImageIO (its headers are slow to compile, and its
// libraries slow to load): built as the module libsd_image_oiio.so, see oiio_module.h.
#include "oiio_module.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <exception>

namespace sd::image_module {
namespace {
using namespace OIIO;

std::unique_ptr<ImageInput> open_input(const std::string& path, std::string& err) {
  auto in = ImageInput::open(path);
  if (!in) {
    const std::string why = OIIO::geterror();
    err = "cannot read image: " + (why.empty() ? std::string("unknown format") : why);
  }
  return in;
}

Status read_size(const std::string& path, int& width, int& height, int& channels, std::string& err) {
  try {
    auto in = open_input(path, err);
    if (!in) return kInvalidInput;
    const ImageSpec& spec = in->spec();
    width = spec.width;
    height = spec.height;
    channels = spec.nchannels;
    return kOk;
  } catch (const std::exception& e) {
    err = e.what();
    return kIoError;
  }
}

Status read(const std::string& path, double max_values, Image& out, std::string& err) {
  try {
    auto in = open_input(path, err);
    if (!in) return kInvalidInput;
    const ImageSpec& spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 ||
        static_cast<double>(spec.width) * spec.height * spec.nchannels > max_values) {
      err = "unsupported image size";
      return kInvalidInput;
    }
    out = Image(spec.width, spec.height, spec.nchannels);
    if (!in->read_image(0, 0, 0, spec.nchannels, TypeDesc::FLOAT, out.data.data())) {
      err = "cannot decode image: " + in->geterror();
      return kInvalidInput;
    }
    in->close();
    return kOk;
  } catch (const std::exception& e) {
    err = e.what();
    return kIoError;
  }
}

Status write(const std::string& format_path, const std::string& temp_path, int width, int height, int channels,
             bool is_float, const void* pixels, const std::vector<std::string>& channel_names, int alpha_channel,
             std::vector<unsigned char>& bytes, std::string& err) {
  try {
    bytes.clear();
    auto out = ImageOutput::create(format_path);
    if (!out) {
      err = "no writer for this extension";
      return kIoError;
    }
    // Into memory where the writer can (the caller then writes every byte and checks each write):
    // some writers ignore a failed write to a file, and leave a cut image on a full disk.
    Filesystem::IOVecOutput memory(bytes);
    const bool in_memory = out->supports("ioproxy") && out->set_ioproxy(&memory);
    ImageSpec spec(width, height, channels, is_float ? TypeDesc::FLOAT : TypeDesc::UINT8);
    if (!channel_names.empty()) spec.channelnames = channel_names;
    spec.alpha_channel = alpha_channel;
    if (is_float) spec.attribute("compression", "zip");
    if (!out->open(in_memory ? format_path : temp_path, spec)) {
      err = "cannot open for writing: " + out->geterror();
      return kIoError;
    }
    if (!out->write_image(is_float ? TypeDesc::FLOAT : TypeDesc::UINT8, pixels)) {
      err = "write failed: " + out->geterror();
      return kIoError;
    }
    if (!out->close()) {
      err = "close failed: " + out->geterror();
      return kIoError;
    }
    if (in_memory && bytes.empty()) {
      err = "the writer produced no bytes";
      return kIoError;
    }
    return kOk;
  } catch (const std::exception& e) {
    err = e.what();
    return kIoError;
  }
}

bool render_text(float* rgb, int width, int height, int x, int y, const std::string& text, int size,
                 const std::string& font, const float* colour) {
  try {
    ImageBuf buf(ImageSpec(width, height, 3, TypeDesc::FLOAT), rgb);
    const bool ok = ImageBufAlgo::render_text(buf, x, y, text, size, font, cspan<float>(colour, 3),
                                              ImageBufAlgo::TextAlignX::Center, ImageBufAlgo::TextAlignY::Baseline);
    OIIO::geterror();  // clear any text-rendering message
    return ok;
  } catch (const std::exception&) {
    return false;
  }
}

const Table kTable{kAbi, read_size, read, write, render_text};
}  // namespace
}  // namespace sd::image_module

extern "C" __attribute__((visibility("default"))) const sd::image_module::Table* sd_image_module_table() {
  return &sd::image_module::kTable;
}
