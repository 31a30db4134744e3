#pragma once
// What the robustness campaign's test files share: a workspace's files and temporaries, and the
// runner of cases that must be refused cleanly (one line, exit code, nothing written, inputs
// intact, no temporary left, in bounded time and memory).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "fixtures.h"

namespace campaign {
namespace test = sd::test;
namespace fs = std::filesystem;

// Temporary files of AtomicFile's naming (".NAME.tmpPID_N.ext") anywhere under `dir`.
inline std::vector<fs::path> temp_files(const fs::path& dir) {
  std::vector<fs::path> found;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename().string().find(".tmp") != std::string::npos)
      found.push_back(e.path());
  return found;
}

// Every file under `dir`, with its bytes.
inline std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename() != "stderr.txt")
      files[fs::relative(e.path(), dir).string()] = test::read_bytes(e.path());
  return files;
}

struct Case {
  std::string args;                 // the command line after the tools folder
  std::vector<std::string> names;   // what the message must contain (the file or option at fault)
  std::vector<std::string> absent;  // outputs that must not appear (relative to the workspace)
  int code = 1;                     // 1: refused input, 2: command-line error
  long max_rss_kb = 0;              // > 0: the run's peak resident memory must stay below this
  long address_space_kb = 0;        // > 0: run under this address-space limit (ulimit -v)
};

/// A tool run with bounds: killed (timed_out) past `seconds`, its address space limited to
/// `address_space_kb` when > 0, its peak resident memory measured.
struct BoundedRun {
  int code = -1;
  std::string err;
  long peak_rss_kb = 0;
  bool timed_out = false;
};

inline BoundedRun run_bounded(const std::string& args, const fs::path& dir, int seconds = 60,
                              long address_space_kb = 0) {
  const fs::path errf = dir / "stderr.txt";
  const std::string cmd = "exec " + std::string(SD_TOOLS_DIR) + "/" + args + " 2> '" + errf.string() + "' > /dev/null";
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (address_space_kb > 0) {
      const struct rlimit lim {
        static_cast<rlim_t>(address_space_kb) * 1024, static_cast<rlim_t>(address_space_kb) * 1024
      };
      ::setrlimit(RLIMIT_AS, &lim);
    }
    ::alarm(static_cast<unsigned>(seconds));  // kept across exec: a hang ends by SIGALRM
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  BoundedRun r;
  int status = 0;
  struct rusage ru {};
  if (pid > 0 && ::wait4(pid, &status, 0, &ru) == pid) {
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.timed_out = WIFSIGNALED(status) && WTERMSIG(status) == SIGALRM;
    r.peak_rss_kb = ru.ru_maxrss;
  }
  r.err = test::read_bytes(errf);
  return r;
}

// Runs every case in workspace `d`: the expected exit code, one line starting "<tool>: error: "
// and naming what it must, no output written, nothing in the workspace changed (inputs intact, no
// file added), no temporary file left.
inline void run_cases(const test::TempDir& d, const std::vector<Case>& cases) {
  const auto before = snapshot(d.path());
  for (const Case& c : cases) {
    INFO(c.args);
    const BoundedRun r = run_bounded(c.args, d.path(), 60, c.address_space_kb);
    INFO(r.err);
    CHECK_FALSE(r.timed_out);
    CHECK(r.code == c.code);
    if (c.max_rss_kb > 0) {
      INFO("peak resident memory " << r.peak_rss_kb << " KiB");
      CHECK(r.peak_rss_kb < c.max_rss_kb);
    }
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    const std::string tool = c.args.substr(0, c.args.find(' '));
    CHECK(r.err.rfind(tool + ": error: ", 0) == 0);
    for (const std::string& n : c.names) CHECK(r.err.find(n) != std::string::npos);
    for (const std::string& a : c.absent) CHECK_FALSE(fs::exists(d / a));
    CHECK(temp_files(d.path()).empty());
    const auto after = snapshot(d.path());
    CHECK(after.size() == before.size());
    for (const auto& [name, bytes] : before) {
      INFO(name);
      CHECK((after.count(name) && after.at(name) == bytes));
    }
  }
}

}  // namespace campaign
