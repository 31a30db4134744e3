#include <fcntl.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <mutex>
#include <set>
#include <sstream>

namespace sd {
namespace fs = std::filesystem;

namespace {
fs::path make_temp_name(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  std::ostringstream name;
  name << "." << target.stem().string() << ".tmp" << ::getpid() << "_" << counter++ << target.extension().string();
  return target.parent_path() / name.str();
}

// The temporary files being written, for the SIGINT/SIGTERM handler: fixed slots of plain
// characters (the handler may only call async-signal-safe functions such as unlink). A file
// beyond the slots is still removed by its destructor on every normal or exceptional exit.
constexpr int kSlots = 64;
constexpr std::size_t kPathMax = 4096;
char g_temp_paths[kSlots][kPathMax];
std::atomic<int> g_temp_used[kSlots];

void remove_temps_and_die(int sig) {
  for (int k = 0; k < kSlots; ++k)
    if (g_temp_used[k].load(std::memory_order_acquire) == 1) ::unlink(g_temp_paths[k]);
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

// Checked at every AtomicFile (a few system calls): a handler the program set itself, or an
// ignored signal, is left alone.
void install_handlers() {
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler != SIG_DFL) continue;
    struct sigaction sa {};
    sa.sa_handler = remove_temps_and_die;
    sigemptyset(&sa.sa_mask);
    ::sigaction(sig, &sa, nullptr);
  }
}

int register_temp(const fs::path& p) {
  const std::string s = p.string();
  if (s.size() + 1 > kPathMax) return -1;
  for (int k = 0; k < kSlots; ++k) {
    int expected = 0;
    if (g_temp_used[k].compare_exchange_strong(expected, 2)) {  // 2: being filled
      std::memcpy(g_temp_paths[k], s.c_str(), s.size() + 1);
      g_temp_used[k].store(1, std::memory_order_release);
      return k;
    }
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot >= 0) g_temp_used[slot].store(0, std::memory_order_release);
}

// Temporary files of our naming (".STEM.tmpPID_N.EXT") next to `target` that no writer holds:
// left by a kill that no handler sees (SIGKILL, power loss). A writer holds an exclusive flock on
// its temporary for as long as it writes, so a temporary is removed only when that lock can be
// taken at once, and only when it is older than a minute (a writer takes its lock right after
// creating the file). The PID in the name is not asked: a writer in another PID namespace (a
// container sharing the folder) has a PID that means nothing here. Each folder is swept once.
void sweep_stale(const fs::path& target) {
  static std::mutex lock;
  static std::set<fs::path> swept;
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  {
    std::lock_guard<std::mutex> g(lock);
    if (!swept.insert(dir).second) return;
  }
  std::string prefix(1, '.');
  prefix += target.stem().string();
  prefix += ".tmp";
  const std::string ext = target.extension().string();
  const std::time_t now = std::time(nullptr);
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind(prefix, 0) != 0 || name.size() < prefix.size() + ext.size() + 3 ||
        name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
      continue;
    const std::string mid = name.substr(prefix.size(), name.size() - prefix.size() - ext.size());  // PID_N
    const std::size_t us = mid.find('_');
    if (us == std::string::npos || us == 0 || us + 1 == mid.size() ||
        mid.find_first_not_of("0123456789_") != std::string::npos || mid.find('_', us + 1) != std::string::npos)
      continue;
    struct stat st {};
    if (::lstat(it->path().c_str(), &st) != 0 || !S_ISREG(st.st_mode) || now - st.st_mtime < 60) continue;
    const int fd = ::open(it->path().c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) ::unlink(it->path().c_str());
    ::close(fd);  // releases the lock
  }
}
}  // namespace

AtomicFile::AtomicFile(fs::path target, bool open_stream) : target_(std::move(target)) {
  std::error_code ec;
  const fs::path dir = target_.parent_path();
  if (!dir.empty()) {
    fs::create_directories(dir, ec);
    if (ec) throw IoError(target_.string() + ": cannot create directory: " + ec.message());
  }
  install_handlers();
  sweep_stale(target_);
  // Created here (never an existing file) and locked for as long as it is written: see sweep_stale.
  // A name already taken (a temporary left by a killed process whose PID this one reuses, as in
  // containers, where PIDs repeat from run to run) moves on to the next number.
  for (int tries = 0;; ++tries) {
    temp_ = make_temp_name(target_);
    lock_fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (lock_fd_ >= 0) break;
    if (errno != EEXIST || tries == 1000)
      throw IoError(target_.string() + ": cannot open for writing: " + std::strerror(errno));
  }
  ::flock(lock_fd_, LOCK_EX | LOCK_NB);
  slot_ = register_temp(temp_);
  if (open_stream) {
    out_.open(temp_, std::ios::binary | std::ios::trunc);
    if (!out_) {
      const int e = errno;
      ::unlink(temp_.c_str());  // no destructor runs for a constructor that throws
      unregister_temp(slot_);
      ::close(lock_fd_);
      throw IoError(target_.string() + ": cannot open for writing: " + std::strerror(e));
    }
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    if (out_.is_open()) out_.close();
    std::error_code ec;
    fs::remove(temp_, ec);
  }
  unregister_temp(slot_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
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
  unregister_temp(slot_);
  slot_ = -1;
  ::close(lock_fd_);
  lock_fd_ = -1;
}

void write_file_atomic(const fs::path& target, const std::string& data) {
  AtomicFile f(target);
  f.stream().write(data.data(), static_cast<std::streamsize>(data.size()));
  f.commit();
}

std::string byte_size(double b) {
  char buf[64];
  if (b >= double(1ull << 30))
    std::snprintf(buf, sizeof buf, "%.1f GiB", b / double(1ull << 30));
  else if (b >= double(1u << 20))
    std::snprintf(buf, sizeof buf, "%.1f MiB", b / double(1u << 20));
  else
    std::snprintf(buf, sizeof buf, "%.0f bytes", b);
  return buf;
}

std::uintmax_t check_input_file(const fs::path& path, std::uintmax_t max_bytes) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int e = errno;
    if (e == ENOENT) throw IoError(path.string() + ": no such file");
    throw IoError(path.string() + ": cannot open: " + std::strerror(e));
  }
  if (S_ISDIR(st.st_mode)) throw IoError(path.string() + ": is a directory, not a file");
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISCHR(st.st_mode)    ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                       : S_ISFIFO(st.st_mode) ? "a FIFO"
                       : S_ISSOCK(st.st_mode) ? "a socket"
                                              : "a special file";
    throw IoError(path.string() + ": is not a regular file (" + kind + ")");
  }
  const auto size = static_cast<std::uintmax_t>(st.st_size);
  if (size > max_bytes)
    throw IoError(path.string() + ": is " + byte_size(static_cast<double>(size)) + ", more than the " +
                  byte_size(static_cast<double>(max_bytes)) + " this input may be");
  return size;
}

std::ifstream open_input_file(const fs::path& path, std::uintmax_t max_bytes) {
  check_input_file(path, max_bytes);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open: " + std::strerror(errno));
  return in;
}

std::string read_text_file(const fs::path& path, std::uintmax_t max_bytes) {
  const std::uintmax_t size = check_input_file(path, max_bytes);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot open: " + std::strerror(errno));
  // Read what stat gave, plus one byte to see a file that grew meanwhile: never more than the bound.
  std::string text(static_cast<std::size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  if (in.bad() || static_cast<std::uintmax_t>(in.gcount()) != size)
    throw IoError(path.string() + ": read failed (the file changed while it was read?)");
  if (in.peek() != std::ifstream::traits_type::eof()) throw IoError(path.string() + ": grew while it was read");
  return text;
}

std::string lower_extension(const fs::path& path) {
  std::string e = path.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

}  // namespace sd
