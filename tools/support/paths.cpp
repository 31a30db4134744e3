#include "paths.h"

#include <sd/core/error.h>

#include <unistd.h>

namespace fs = std::filesystem;

namespace sd::tools {

void PathPlan::read(const std::string& what, const fs::path& path) {
  if (!path.empty()) reads_.push_back({what, path});
}

void PathPlan::write(const std::string& what, const fs::path& path) {
  if (!path.empty()) writes_.push_back({what, path});
}

bool PathPlan::same_file(const fs::path& a, const fs::path& b) {
  std::error_code ea, eb;
  if (fs::exists(a, ea) && fs::exists(b, eb)) {
    std::error_code e;
    const bool same = fs::equivalent(a, b, e);
    if (!e) return same;
  }
  std::error_code e1, e2;
  const fs::path ca = fs::weakly_canonical(fs::absolute(a, e1), e1), cb = fs::weakly_canonical(fs::absolute(b, e2), e2);
  if (e1 || e2) return fs::absolute(a).lexically_normal() == fs::absolute(b).lexically_normal();
  return ca == cb;
}

namespace {
// Throws unless `path` can be written: not a folder itself, and its nearest existing ancestor a
// folder this process may create files in (outputs make their missing parent folders).
void check_writable(const std::string& what, const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InvalidInput(what + " " + path.string() + " is a folder: give a file path");
  fs::path dir = fs::absolute(path, ec).parent_path();
  while (!dir.empty() && !fs::exists(fs::symlink_status(dir, ec)) && dir != dir.parent_path()) dir = dir.parent_path();
  if (!fs::is_directory(dir, ec))
    throw InvalidInput(what + " " + path.string() + ": " + dir.string() + " is not a folder");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InvalidInput(what + " " + path.string() + ": cannot write in " + dir.string() + " (permission denied or read-only)");
}
}  // namespace

void PathPlan::check() const {
  for (std::size_t i = 0; i < writes_.size(); ++i) {
    const Entry& w = writes_[i];
    check_writable(w.what, w.path);
    for (const Entry& r : reads_)
      if (same_file(w.path, r.path))
        throw InvalidInput(w.what + " " + w.path.string() + " is the " + r.what + " (" + r.path.string() +
                           "): choose another output path (inputs are never overwritten)");
    for (std::size_t j = 0; j < i; ++j)
      if (same_file(w.path, writes_[j].path))
        throw InvalidInput(w.what + " " + w.path.string() + " and " + writes_[j].what + " " + writes_[j].path.string() +
                           " are the same file: give each output its own path");
  }
}

}  // namespace sd::tools
