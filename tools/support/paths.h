#pragma once
// Every path a command reads and writes, checked before any work is done: no output names an input
// and no two outputs name the same file (nothing a user gave is ever overwritten, no output
// silently replaces another). One plan per command; the tools register their paths and call
// check() before reading or computing anything heavy. And the one home of the names of rendered
// views: a camera's file stem, the before/after/sheet images of a view, an animation's frames.
#include <sd/splat/camera.h>

#include <filesystem>
#include <string>
#include <vector>

namespace sd::tools {

/// Output file stem for a camera: its image name without directories or image extension
/// (camera_<id> when that leaves nothing). Throws InvalidInput for a name that holds a NUL or
/// control character, that would make a hidden file ('.' first) or that is over 200 bytes.
std::string camera_frame_name(const Camera& camera);

/// One output file stem per camera (camera_frame_name), repeated names made unique by appending
/// the camera's index ("_7").
std::vector<std::string> unique_frame_names(const std::vector<Camera>& cameras);

/// The stems of `count` orbit views (orbit_camera_name: orbit_000, orbit_001, …), known before
/// the orbit's cameras are (they frame the scene after the edit).
std::vector<std::string> orbit_frame_names(int count);

/// Where the before/after rendering of view `name` goes: dir/before/<name>.png,
/// dir/after/<name>.png and dir/sheet_<name>.png (the two side by side).
struct ViewPaths {
  std::filesystem::path before, after, sheet;
};
ViewPaths view_paths(const std::filesystem::path& dir, const std::string& name);

/// Frame k of view `name` of an animation: dir/frames/<name>_<k, four digits>.png.
std::filesystem::path frame_path(const std::filesystem::path& dir, const std::string& name, int k);

class PathPlan {
 public:
  /// A file the command reads; `what` names it in messages ("input", "--cage"). Empty paths are
  /// ignored (an option not given).
  void read(const std::string& what, const std::filesystem::path& path);
  /// A file the command writes.
  void write(const std::string& what, const std::filesystem::path& path);
  /// The images of views `names` rendered into `dir`: each view's before/after images and sheet
  /// (view_paths) when `stills`, and its animation frames [first_frame, last_frame) (frame_path).
  void write_views(const std::filesystem::path& dir, const std::vector<std::string>& names, bool stills,
                   int first_frame = 0, int last_frame = 0);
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
