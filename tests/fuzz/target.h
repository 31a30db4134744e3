#pragma once
// Fuzz targets: one per parser. Each takes arbitrary bytes, hands them to the parser exactly as a
// user's file would be (written to a temporary file with the format's extension) and checks what
// an accepted input gives. A refusal is an sd::Error; anything else (another exception, a failed
// check here, a sanitizer report, a crash) is a bug.
//
// The same targets run under libFuzzer (`make fuzz`, one executable each, fuzz_entry.cpp) and in
// the default test suite, which replays the seed corpus in tests/fuzz/corpus/ and every input that
// once failed (tests/fuzz/regressions/<target>/) through them.
#include <sd/core/error.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace sd::fuzz {

/// Returns true when the parser accepted the input (and the checks held), false on a refusal.
using TargetFn = bool (*)(const std::uint8_t* data, std::size_t size);

struct Target {
  const char* name;
  TargetFn run;
};

/// Every target linked into this executable, in registration order.
std::vector<Target>& targets();

struct Register {
  Register(const char* name, TargetFn fn) { targets().push_back({name, fn}); }
};

/// What an accepted input broke: not an sd::Error, so it escapes the targets' refusal handling.
class Violation : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Throws Violation(what) unless `ok`.
inline void check(bool ok, const char* what) {
  if (!ok) throw Violation(what);
}

/// Writes the bytes to this process's scratch file with the given extension (".ply") and returns
/// its path; the same path each time, in /dev/shm when there is one.
std::filesystem::path scratch_file(const std::uint8_t* data, std::size_t size, const std::string& extension);

/// Runs `body`, treating sd::Error as a refusal (nothing to check): true when it ran through.
template <class F>
bool refusal_ok(F&& body) {
  try {
    body();
    return true;
  } catch (const sd::Error&) {
    return false;
  }
}

}  // namespace sd::fuzz

#define SD_FUZZ_TARGET(name)                                                        \
  static bool sd_fuzz_##name(const std::uint8_t* data, std::size_t size);           \
  static const ::sd::fuzz::Register sd_fuzz_register_##name(#name, sd_fuzz_##name); \
  static bool sd_fuzz_##name(const std::uint8_t* data, std::size_t size)
