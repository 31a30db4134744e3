#include "support/failed_allocation.h"

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define SD_TRACK_ALLOCATIONS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SD_TRACK_ALLOCATIONS 0
#endif
#endif
#ifndef SD_TRACK_ALLOCATIONS
#define SD_TRACK_ALLOCATIONS 1
#endif

namespace {
std::atomic<std::size_t> g_failed{0};
}

namespace sd::tools {
std::size_t failed_allocation_bytes() { return g_failed.load(std::memory_order_relaxed); }
}  // namespace sd::tools

#if SD_TRACK_ALLOCATIONS
// The replaceable global allocation functions (the aligned and nothrow forms keep the library's,
// which do not come here). Only what is needed to learn the size of a failed request.
void* operator new(std::size_t n) {
  if (void* p = std::malloc(n ? n : 1)) return p;
  g_failed.store(n, std::memory_order_relaxed);
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return ::operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif
