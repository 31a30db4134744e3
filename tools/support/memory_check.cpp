#include "support/memory_check.h"

#include <sd/core/error.h>
#include <sd/core/memory.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>

namespace sd::tools {

void check_image_memory(const std::vector<Camera>& cameras, const std::string& what, double bytes_per_pixel) {
  const double available = available_memory_bytes();
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const double need =
        static_cast<double>(cameras[k].width) * static_cast<double>(cameras[k].height) * bytes_per_pixel;
    if (available > 0 && need > available) {
      char msg[256];
      std::snprintf(msg, sizeof msg,
                    ": camera %zu: a %dx%d image needs about %.1f GiB, more than the %.1f GiB of memory available", k,
                    cameras[k].width, cameras[k].height, need / double(1u << 30), available / double(1u << 30));
      throw InvalidInput(what + msg);
    }
  }
}

}  // namespace sd::tools
