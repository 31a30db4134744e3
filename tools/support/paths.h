#pragma once
// Every path a command reads and writes, checked before any work is done: no output names an input
// and no two outputs name the same file (nothing a user gave is ever overwritten, no output
// silently replaces another). One plan per command; the tools register their paths and call
// check() before reading or computing anything heavy.
#include <filesystem>
#include <string>
#include <vector>

namespace sd::tools {

class PathPlan {
 public:
  /// A file the command reads; `what` names it in messages ("input", "--cage"). Empty paths are
  /// ignored (an option not given).
  void read(const std::string& what, const std::filesystem::path& path);
  /// A file the command writes.
  void write(const std::string& what, const std::filesystem::path& path);
  /// Throws sd::InvalidInput with one line for the first output that is the same file as an input
  /// or as an earlier output, is a folder, or lies where nothing can be written (under a file, or
  /// in a folder without write permission).
  void check() const;

  /// The same file: std::filesystem::equivalent where both exist (symbolic links, hard links,
  /// "./x" and "x"), the normalised absolute paths (symbolic links of the existing part resolved)
  /// otherwise.
  static bool same_file(const std::filesystem::path& a, const std::filesystem::path& b);

 private:
  struct Entry {
    std::string what;
    std::filesystem::path path;
  };
  std::vector<Entry> reads_, writes_;
};

}  // namespace sd::tools
