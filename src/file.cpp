#include <sd/core/error.h>
#include <sd/core/file.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <sstream>
#include <unistd.h>

namespace sd {
namespace fs = std::filesystem;

namespace {
fs::path make_temp_name(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  std::ostringstream name;
  name << "." << target.stem().string() << ".tmp" << ::getpid() << "_" << counter++
       << target.extension().string();
  return target.parent_path() / name.str();
}
}  // namespace

AtomicFile::AtomicFile(fs::path target, bool open_stream) : target_(std::move(target)) {
  std::error_code ec;
  const fs::path dir = target_.parent_path();
  if (!dir.empty()) {
    fs::create_directories(dir, ec);
    if (ec) throw IoError(target_.string() + ": cannot create directory: " + ec.message());
  }
  temp_ = make_temp_name(target_);
  if (open_stream) {
    out_.open(temp_, std::ios::binary | std::ios::trunc);
    if (!out_) throw IoError(target_.string() + ": cannot open for writing: " + std::strerror(errno));
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    if (out_.is_open()) out_.close();
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicFile::commit() {
  if (out_.is_open()) {
    out_.flush();
    if (!out_) throw IoError(target_.string() + ": write failed (disk full?)");
    out_.close();
    if (out_.fail()) throw IoError(target_.string() + ": close failed");
  }
  std::error_code ec;
  fs::rename(temp_, target_, ec);
  if (ec) throw IoError(target_.string() + ": cannot rename temporary file: " + ec.message());
  committed_ = true;
}

void write_file_atomic(const fs::path& target, const std::string& data) {
  AtomicFile f(target);
  f.stream().write(data.data(), static_cast<std::streamsize>(data.size()));
  f.commit();
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IoError(path.string() + ": read failed");
  return ss.str();
}

std::string lower_extension(const fs::path& path) {
  std::string e = path.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

}  // namespace sd
