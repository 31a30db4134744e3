#include <sd/core/checksum.h>
#include <zlib.h>

#include <algorithm>

namespace sd {

std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc) {
  // zlib takes 32-bit lengths: longer blocks in pieces.
  const auto* p = static_cast<const Bytef*>(data);
  uLong c = crc;
  while (bytes > 0) {
    const std::size_t n = std::min<std::size_t>(bytes, 1u << 30);
    c = ::crc32(c, p, static_cast<uInt>(n));
    p += n, bytes -= n;
  }
  return static_cast<std::uint32_t>(c);
}

}  // namespace sd
