#include "support/memory_check.h"

#include <sd/core/error.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>

namespace sd::tools {

// MemAvailable of /proc/meminfo (what can be allocated without swapping), else the physical pages.
double available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
}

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
