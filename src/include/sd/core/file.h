#pragma once
/// \file Atomic file output: write to a temporary file beside the target, rename on commit.
///
/// Outputs never appear half-written: if the writer throws or is destroyed before `commit()`,
/// the temporary file is removed and the target (if it existed) is untouched.
#include <filesystem>
#include <fstream>
#include <string>

namespace sd {

/// A file written under a temporary name and renamed into place on commit().
/// SIGINT, SIGTERM and SIGHUP (when the program has not set its own handlers) remove the temporary
/// files being written before the process ends; a later AtomicFile in the same folder removes the
/// temporaries of this naming whose process is gone (SIGKILL leaves them).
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
  int slot_ = -1;  // in the list the SIGINT/SIGTERM handler removes
};

/// Writes `data` to `target` atomically.
void write_file_atomic(const std::filesystem::path& target, const std::string& data);

/// Reads a whole file (binary-safe). Throws IoError naming the file.
std::string read_text_file(const std::filesystem::path& path);

/// The extension of `path`, lower-cased, with its dot (".ply"); empty when there is none.
std::string lower_extension(const std::filesystem::path& path);

}  // namespace sd
