#include <fcntl.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <utime.h>

#include <catch2/catch.hpp>
#include <csignal>
#include <ctime>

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
  CHECK(test::read_bytes(target) == "hello");                         // the old file is intact
  CHECK(std::distance(fs::directory_iterator(dir.path()), {}) == 1);  // no temporary left
}

TEST_CASE("write_file_atomic creates directories; read_text_file reports missing files", "[core][io]") {
  test::TempDir dir;
  write_file_atomic(dir / "a/b/c.txt", "x");
  CHECK(test::read_bytes(dir / "a/b/c.txt") == "x");
  CHECK_THROWS_AS(read_text_file(dir / "nope.txt"), IoError);
}

TEST_CASE("inputs are regular files of bounded size, checked before they are opened", "[core][io]") {
  test::TempDir dir;
  CHECK_THROWS_WITH(read_text_file(dir / "nope.txt"), Catch::EndsWith("nope.txt: no such file"));
  CHECK_THROWS_WITH(read_text_file(dir.path()), Catch::EndsWith(": is a directory, not a file"));
  CHECK_THROWS_WITH(read_text_file("/dev/zero"), "/dev/zero: is not a regular file (a character device)");
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  CHECK_THROWS_WITH(open_input_file(dir / "fifo"), Catch::EndsWith("fifo: is not a regular file (a FIFO)"));
  write_file_atomic(dir / "ten.txt", "0123456789");
  CHECK(read_text_file(dir / "ten.txt", 10) == "0123456789");
  CHECK_THROWS_WITH(read_text_file(dir / "ten.txt", 9),
                    Catch::EndsWith("ten.txt: is 10 bytes, more than the 9 bytes this input may be"));
  std::filesystem::create_symlink(dir / "ten.txt", dir / "link.txt");  // links are followed
  CHECK(check_input_file(dir / "link.txt") == 10);
}

TEST_CASE("a temporary name left by a killed process of the same PID is stepped over", "[core][io]") {
  // In a container PIDs repeat from run to run: a killed run's ".x.tmpPID_N.ply" may carry this
  // process's PID and the next numbers; the writer takes a free name and leaves those alone.
  test::TempDir dir;
  std::string probe;
  {
    AtomicFile f(dir / "x.ply");
    probe = f.temp_path().filename().string();  // ".x.tmpPID_N.ply"
  }
  const std::size_t us = probe.rfind('_');
  const long next = std::stol(probe.substr(us + 1)) + 1;
  for (long k = next; k < next + 20; ++k)
    test::write_text(dir / (probe.substr(0, us + 1) + std::to_string(k) + ".ply"), "left by a killed run");
  write_file_atomic(dir / "x.ply", "whole");
  CHECK(test::read_bytes(dir / "x.ply") == "whole");
  for (long k = next; k < next + 20; ++k)
    CHECK(test::read_bytes(dir / (probe.substr(0, us + 1) + std::to_string(k) + ".ply")) == "left by a killed run");
}

TEST_CASE("SIGTERM and SIGINT remove the temporary files being written; a later run sweeps a dead process's",
          "[core][file][signal]") {
  test::TempDir d;
  auto temporaries = [&] {
    std::size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(d.path()))
      if (e.path().filename().string().find(".tmp") != std::string::npos) ++n;
    return n;
  };
  for (int sig : {SIGTERM, SIGINT}) {
    INFO("signal " << sig);
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
      // As in a tool: the default dispositions (the test framework has its own handlers).
      ::signal(SIGTERM, SIG_DFL);
      ::signal(SIGINT, SIG_DFL);
      // Mid-write: two files open, neither committed, then the signal arrives.
      AtomicFile a(d / "big.ply"), b(d / "other.obj");
      a.stream() << std::string(1 << 20, 'x');
      a.stream().flush();
      b.stream() << "v 0 0 0\n";
      b.stream().flush();
      ::raise(sig);
      ::_exit(0);  // not reached: the default action ends the process
    }
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == sig);  // it still dies by the signal, as its parent expects
    CHECK(temporaries() == 0);
    CHECK_FALSE(std::filesystem::exists(d / "big.ply"));
  }
  // A temporary of our naming that no writer holds and that is over a minute old (as SIGKILL leaves
  // one) is removed by the next write in that folder. Kept: one a writer holds (its flock), even
  // when the PID in its name is gone here — a writer in another PID namespace, whose PID means
  // nothing to kill(pid, 0) — one younger than a minute, and files of other naming.
  const pid_t gone = ::fork();
  REQUIRE(gone >= 0);
  if (gone == 0) ::_exit(0);
  ::waitpid(gone, nullptr, 0);
  const std::string stale = ".scene.tmp1_0.ply", held = ".scene.tmp" + std::to_string(gone) + "_0.ply",
                    young = ".scene.tmp" + std::to_string(gone) + "_1.ply";
  for (const std::string& name : {stale, held, young}) test::write_text(d / name, "half");
  test::write_text(d / ".scene.tmpnotes.ply", "not ours");
  const std::time_t old = std::time(nullptr) - 120;
  for (const std::string& name : {stale, held}) {
    const struct utimbuf t { old, old };
    REQUIRE(::utime((d / name).c_str(), &t) == 0);
  }
  const int holder = ::open((d / held).c_str(), O_RDWR | O_CLOEXEC);
  REQUIRE(holder >= 0);
  REQUIRE(::flock(holder, LOCK_EX) == 0);
  write_file_atomic(d / "scene.ply", "whole");
  ::close(holder);
  CHECK_FALSE(std::filesystem::exists(d / stale));
  CHECK(std::filesystem::exists(d / held));
  CHECK(std::filesystem::exists(d / young));
  CHECK(std::filesystem::exists(d / ".scene.tmpnotes.ply"));
  CHECK(test::read_bytes(d / "scene.ply") == "whole");
}
