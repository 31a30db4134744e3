// Binding caches (`--bind-cache`): header, trailer and every record read back in chunks.
#include <sd/core/coords/binding.h>

#include "target.h"

SD_FUZZ_TARGET(binding_cache) {
  const auto path = sd::fuzz::scratch_file(data, size, ".bind");
  return sd::fuzz::refusal_ok([&] {
    sd::BindingReader r(path, sd::BindingKey{});
    const std::size_t n = r.key().points;
    for (std::size_t first = 0; first < n; first += 7) {
      const std::size_t count = std::min<std::size_t>(7, n - first);
      const sd::CageBinding b = r.read(first, count);
      sd::fuzz::check(static_cast<std::size_t>(b.points()) == count, "binding: chunk of the wrong size");
      for (Eigen::Index i = 0; i < b.points(); ++i) (void)b.inside(i);
    }
  });
}
