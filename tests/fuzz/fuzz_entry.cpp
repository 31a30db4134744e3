// libFuzzer's entry point: runs the target named SD_FUZZ_TARGET_NAME (one executable per target).
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "target.h"

namespace {
sd::fuzz::TargetFn find_target() {
  for (const auto& t : sd::fuzz::targets())
    if (std::strcmp(t.name, SD_FUZZ_TARGET_NAME) == 0) return t.run;
  std::fprintf(stderr, "fuzz: no target named %s is linked\n", SD_FUZZ_TARGET_NAME);
  std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const sd::fuzz::TargetFn run = find_target();
  run(data, size);
  return 0;
}
