#include <catch2/catch.hpp>

#include <sd/core/error.h>
#include <sd/core/file.h>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

TEST_CASE("AtomicFile writes on commit and leaves nothing otherwise", "[core][io]") {
  test::TempDir dir;
  const fs::path target = dir / "out.txt";
  {
    AtomicFile f(target);
    f.stream() << "hello";
    CHECK_FALSE(fs::exists(target));  // not visible before commit
    f.commit();
  }
  CHECK(test::read_bytes(target) == "hello");
  {
    AtomicFile f(target);
    f.stream() << "partial";
    // destroyed without commit, as when a writer throws
  }
  CHECK(test::read_bytes(target) == "hello");  // the old file is intact
  CHECK(std::distance(fs::directory_iterator(dir.path()), {}) == 1);  // no temporary left
}

TEST_CASE("write_file_atomic creates directories; read_text_file reports missing files", "[core][io]") {
  test::TempDir dir;
  write_file_atomic(dir / "a/b/c.txt", "x");
  CHECK(test::read_bytes(dir / "a/b/c.txt") == "x");
  CHECK_THROWS_AS(read_text_file(dir / "nope.txt"), IoError);
}
