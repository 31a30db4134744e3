#pragma once
/// \file Float images and image files (PNG, JPEG, EXR through OpenImageIO).
///
/// Pixels are interleaved float channels, rows top to bottom: value of channel c at (x, y) is
/// `data[(y * width + x) * channels + c]`. Colour values are linear as the renderer produced them;
/// 8-bit files store round(clamp(v, 0, 1) * 255) with no gamma change, as the reference 3DGS
/// viewer saves its renders.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace sd {

/// Interleaved float pixels (layout in the file comment).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> data;  ///< width*height*channels values

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), data(static_cast<size_t>(w) * h * c, fill) {}
  float& at(int x, int y, int c) { return data[(static_cast<size_t>(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return data[(static_cast<size_t>(y) * width + x) * channels + c]; }
  bool empty() const { return data.empty(); }
};

/// 8-bit quantization used for every 8-bit output: round(clamp(v,0,1)*255).
unsigned char quantize_u8(float v);

/// Reads PNG, JPEG, EXR (anything OpenImageIO reads) into float; 8-bit data maps to [0,1].
/// Throws IoError / InvalidInput naming the file.
Image read_image(const std::filesystem::path& path);

/// Reads only the size of an image file (width, height, channels). Throws like read_image.
void read_image_size(const std::filesystem::path& path, int& width, int& height, int& channels);

/// Writes by extension: .png/.jpg as 8-bit (1, 3 or 4 channels), .exr as 32-bit float.
/// `channel_names` (EXR only) names the channels, e.g. {"R","G","B","A","Z"}; default RGB(A).
/// Atomic (temporary file + rename). Throws IoError.
void write_image(const std::filesystem::path& path, const Image& image,
                 const std::vector<std::string>& channel_names = {});

/// Composes panels left to right on a dark background with a label strip above each
/// ("before" | "after"). Panels may differ in size (top aligned) but must have the same
/// channel count; the result has 3 channels (alpha is dropped). Labels are drawn with the
/// DejaVu Sans font when present; without a font the strip stays blank.
Image side_by_side(const std::vector<Image>& panels, const std::vector<std::string>& labels);

/// RGB of `image` over a background: an RGBA image composited as c·a + bg·(1 − a) (straight
/// alpha, as NeRF-synthetic PNGs store it); an RGB one copied. Throws for fewer than 3 channels.
Image composite_over(const Image& image, const std::array<float, 3>& background);

/// Channels [first, first+count) of `image` as a new image.
Image select_channels(const Image& image, int first, int count);

}  // namespace sd
