#pragma once
/// \file Atomic file output: write to a temporary file beside the target, rename on commit.
///
/// Outputs never appear half-written: if the writer throws or is destroyed before `commit()`,
/// the temporary file is removed and the target (if it existed) is untouched.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace sd {

/// A file written under a temporary name and renamed into place on commit().
/// SIGINT, SIGTERM and SIGHUP (when the program has not set its own handlers) remove the temporary
/// files being written before the process ends; a later AtomicFile in the same folder removes the
/// temporaries of this naming (SIGKILL leaves them) that are over a minute old and that no writer
/// holds: each writer keeps an exclusive flock on its temporary until commit or destruction.
class AtomicFile {
 public:
  /// Opens a temporary file in the directory of `target` (created if missing).
  /// The temporary keeps `target`'s extension so format-by-extension writers work on it.
  /// Throws IoError when the directory cannot be created or the file cannot be opened.
  explicit AtomicFile(std::filesystem::path target, bool open_stream = true);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// Binary output stream on the temporary file (valid when constructed with open_stream).
  std::ofstream& stream() { return out_; }
  /// Path of the temporary file (for writers that open files themselves).
  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }

  /// Flushes, checks the stream and renames the temporary onto the target. Throws IoError.
  void commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  std::ofstream out_;
  bool committed_ = false;
  int slot_ = -1;     // in the list the SIGINT/SIGTERM handler removes
  int lock_fd_ = -1;  // holds the flock on the temporary
};

/// Writes `data` to `target` atomically.
void write_file_atomic(const std::filesystem::path& target, const std::string& data);

/// Bound of any input file (scenes, images, checkpoints): 64 GiB.
inline constexpr std::uintmax_t kMaxInputBytes = std::uintmax_t{64} << 30;
/// Bound of a text file read whole (meshes, signals, lists): 4 GiB.
inline constexpr std::uintmax_t kMaxTextBytes = std::uintmax_t{4} << 30;
/// Bound of a JSON settings file (edit files, cameras, recipes): 256 MiB.
inline constexpr std::uintmax_t kMaxJsonBytes = std::uintmax_t{256} << 20;

/// Checks that `path` names an existing regular file (symbolic links followed) of at most
/// `max_bytes`, before anything opens it: a directory, device, FIFO or socket would hang a reader
/// or grow its memory without end. Returns the file's size. Throws IoError with one line naming
/// the file ("scene.ply: is a directory", "/dev/zero: is not a regular file (a character device)").
std::uintmax_t check_input_file(const std::filesystem::path& path, std::uintmax_t max_bytes = kMaxInputBytes);

/// check_input_file, then opens the file for binary reading. Throws IoError naming the file.
std::ifstream open_input_file(const std::filesystem::path& path, std::uintmax_t max_bytes = kMaxInputBytes);

/// Reads a whole regular file of at most `max_bytes` (binary-safe). Throws IoError naming the file.
std::string read_text_file(const std::filesystem::path& path, std::uintmax_t max_bytes = kMaxTextBytes);

/// A byte count for messages: "812 bytes", "3.4 MiB", "2.1 GiB".
std::string byte_size(double bytes);

/// The extension of `path`, lower-cased, with its dot (".ply"); empty when there is none.
std::string lower_extension(const std::filesystem::path& path);

}  // namespace sd
