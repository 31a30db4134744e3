#include "support/paths.h"

#include <sd/core/error.h>
#include <sd/core/parse.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace fs = std::filesystem;

namespace sd::tools {

std::string camera_frame_name(const Camera& c) {
  if (has_control_character(c.name))
    throw InvalidInput("camera " + std::to_string(c.id) + ": its name '" + shown(c.name) +
                       "' holds a NUL or control character and cannot name an output file");
  std::filesystem::path p = std::filesystem::path(c.name).filename();
  const std::string ext = p.extension().string();
  if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".JPG" || ext == ".PNG" || ext == ".exr") p = p.stem();
  std::string s = p.string();
  if (s.empty() || s == "." || s == "..") s = "camera_" + std::to_string(c.id);
  if (s.front() == '.')  // a hidden file in the output folder (".bashrc"): never what a frame should be
    throw InvalidInput("camera " + std::to_string(c.id) + ": its name '" + shown(c.name) +
                       "' would make a hidden file ('.' first); rename it in the camera file");
  if (s.size() > 200)
    throw InvalidInput("camera " + std::to_string(c.id) + ": its name '" + shown(c.name) +
                       "' is too long for an output file (200 bytes at most)");
  return s;
}

std::vector<std::string> unique_frame_names(const std::vector<Camera>& cameras) {
  std::vector<std::string> names;
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    std::string n = camera_frame_name(cameras[k]);
    if (std::find(names.begin(), names.end(), n) != names.end()) n.append(1, '_').append(std::to_string(k));
    names.push_back(n);
  }
  return names;
}

std::vector<std::string> orbit_frame_names(int count) {
  std::vector<std::string> names;
  for (int k = 0; k < count; ++k) names.push_back(orbit_camera_name(k));
  return names;
}

ViewPaths view_paths(const fs::path& dir, const std::string& name) {
  return {dir / "before" / (name + ".png"), dir / "after" / (name + ".png"), dir / ("sheet_" + name + ".png")};
}

fs::path frame_path(const fs::path& dir, const std::string& name, int k) {
  char number[16];
  std::snprintf(number, sizeof number, "_%04d.png", k);
  return dir / "frames" / (name + number);
}

void PathPlan::write_views(const fs::path& dir, const std::vector<std::string>& names, bool stills, int first_frame,
                           int last_frame) {
  for (const std::string& n : names) {
    if (stills) {
      const ViewPaths v = view_paths(dir, n);
      write("before image", v.before);
      write("after image", v.after);
      write("sheet", v.sheet);
    }
    for (int k = first_frame; k < last_frame; ++k) write("frame", frame_path(dir, n, k));
  }
}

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
    throw InvalidInput(what + " " + path.string() + ": cannot write in " + dir.string() +
                       " (permission denied or read-only)");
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
