#include "target.h"

#include <unistd.h>

#include <fstream>

namespace sd::fuzz {

std::vector<Target>& targets() {
  static std::vector<Target> all;
  return all;
}

std::filesystem::path scratch_file(const std::uint8_t* data, std::size_t size, const std::string& extension) {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    if (std::filesystem::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0)
      return std::filesystem::path("/dev/shm");
    return std::filesystem::temp_directory_path();
  }();
  const std::filesystem::path p = dir / ("sd_fuzz_" + std::to_string(::getpid()) + extension);
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) throw std::runtime_error("fuzz: cannot write the scratch file " + p.string());
  return p;
}

}  // namespace sd::fuzz
