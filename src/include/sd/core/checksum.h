#pragma once
/// \file CRC-32 (zlib's, the ISO-HDLC polynomial of gzip and PNG) for the integrity of the files
/// the toolkit writes for itself: checkpoints and binding caches.
#include <cstddef>
#include <cstdint>

namespace sd {

/// CRC-32 of `bytes` bytes, continuing from `crc` (0 to start).
std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc = 0);

}  // namespace sd
