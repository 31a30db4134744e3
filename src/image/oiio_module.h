#pragma once
// The interface between sd_core's image functions (image/io.cpp) and the OpenImageIO module
// (image/oiio_module.cpp, built as libsd_image_oiio.so and loaded with dlopen on the first image
// read or write). OpenImageIO links about 260 shared libraries on Debian 12; loading them costs
// half a second, which every tool paid at start even when it never touched an image.
//
// Both sides are built together by one compiler, so the table passes C++ types; exceptions never
// cross it: each function returns a status and fills `err`.
#include <sd/core/image/image.h>

#include <string>
#include <vector>

namespace sd::image_module {

enum Status : int { kOk = 0, kInvalidInput = 1, kIoError = 2 };

inline constexpr int kAbi = 2;

struct Table {
  int abi;  ///< kAbi of the module that filled the table
  /// Size of the first subimage.
  Status (*read_size)(const std::string& path, int& width, int& height, int& channels, std::string& err);
  /// Whole first subimage as float; `max_values` bounds width·height·channels (checked before allocation).
  Status (*read)(const std::string& path, double max_values, Image& out, std::string& err);
  /// Encodes `pixels` (float, or uint8 when !is_float) with the writer chosen by `format_path`'s
  /// extension: into `bytes` when that writer can write to memory, else to the file `temp_path`
  /// (`bytes` then empty).
  Status (*write)(const std::string& format_path, const std::string& temp_path, int width, int height, int channels,
                  bool is_float, const void* pixels, const std::vector<std::string>& channel_names, int alpha_channel,
                  std::vector<unsigned char>& bytes, std::string& err);
  /// Draws `text` centred at x, baseline y, into interleaved float RGB pixels; false without effect on failure.
  bool (*render_text)(float* rgb, int width, int height, int x, int y, const std::string& text, int size,
                      const std::string& font, const float* colour);
};

}  // namespace sd::image_module

/// The module's one exported symbol.
extern "C" const sd::image_module::Table* sd_image_module_table();
