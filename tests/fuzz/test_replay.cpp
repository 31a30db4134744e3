// The fuzz targets in the default suite: every seed is accepted; every input that once failed
// (tests/fuzz/regressions/<target>/) and a deterministic set of mutations of the seeds (cuts,
// flipped bits, overwritten bytes) are accepted or refused with an sd::Error — never anything else.
#include <sd/core/rng.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <set>

#include "fixtures.h"
#include "seeds.h"
#include "target.h"

using namespace sd;

namespace {
const fuzz::Target* find(const std::string& name) {
  for (const auto& t : fuzz::targets())
    if (name == t.name) return &t;
  return nullptr;
}
bool run(const fuzz::Target& t, const std::string& bytes) {
  return t.run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}
}  // namespace

TEST_CASE("every fuzz target has seeds, and accepts them", "[fuzz]") {
  const auto seeds = fuzz::make_seeds();
  std::set<std::string> names;
  for (const auto& t : fuzz::targets()) names.insert(t.name);
  for (const auto& t : fuzz::targets()) {
    INFO(t.name);
    REQUIRE(seeds.count(t.name) == 1);
    REQUIRE_FALSE(seeds.at(t.name).empty());
    for (const std::string& s : seeds.at(t.name)) CHECK(run(t, s));
  }
  for (const auto& [name, inputs] : seeds) CHECK(names.count(name) == 1);
  CHECK(names.size() == 20);
}

TEST_CASE("fuzz regressions and seed mutations are accepted or refused cleanly", "[fuzz]") {
  const std::filesystem::path regressions = std::filesystem::path(SD_SOURCE_DIR) / "tests/fuzz/regressions";
  std::size_t replayed = 0;
  if (std::filesystem::is_directory(regressions))
    for (const auto& dir : std::filesystem::directory_iterator(regressions)) {
      const fuzz::Target* t = find(dir.path().filename().string());
      INFO(dir.path());
      REQUIRE(t);
      for (const auto& f : std::filesystem::directory_iterator(dir.path())) {
        INFO(f.path());
        CHECK_NOTHROW(run(*t, test::read_bytes(f.path())));
        ++replayed;
      }
    }
  UNSCOPED_INFO("regression inputs replayed: " << replayed);

  Rng rng(11);
  std::size_t refused = 0, total = 0;
  for (const auto& [name, inputs] : fuzz::make_seeds()) {
    const fuzz::Target* t = find(name);
    REQUIRE(t);
    for (const std::string& seed : inputs) {
      for (int k = 0; k < 40; ++k) {
        std::string m = seed;
        const std::size_t at = static_cast<std::size_t>(rng.next() % (m.size() + 1));
        switch (k % 4) {
          case 0:
            m.resize(at);
            break;  // cut
          case 1:
            if (at < m.size()) m[at] = static_cast<char>(m[at] ^ (1 << (rng.next() % 8)));
            break;
          case 2:
            if (at < m.size()) m[at] = "\0\xff-9e.,\n 0x"[rng.next() % 11];
            break;
          default:
            m.insert(at, std::string(1 + rng.next() % 9, "9\xff 0-"[rng.next() % 5]));
        }
        INFO(name << " mutation " << k);
        bool accepted = false;
        REQUIRE_NOTHROW(accepted = run(*t, m));
        refused += !accepted, ++total;
      }
    }
  }
  // The mutations reach the parsers' refusals (a harness that accepted everything would check nothing).
  CHECK(refused > total / 10);
}
