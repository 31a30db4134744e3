#include <sd/core/error.h>
#include <sd/core/file.h>
#include <signal.h>
#include <sys/types.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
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

// Temporary files of our naming (".STEM.tmpPID_N.EXT") next to `target` whose process is gone:
// left by a kill that no handler sees (SIGKILL, power loss). Each folder is swept once per process.
void sweep_stale(const fs::path& target) {
  static std::mutex lock;
  static std::set<fs::path> swept;
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  {
    std::lock_guard<std::mutex> g(lock);
    if (!swept.insert(dir).second) return;
  }
  const std::string prefix = "." + target.stem().string() + ".tmp", ext = target.extension().string();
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
    const long pid = std::strtol(mid.substr(0, us).c_str(), nullptr, 10);
    if (pid <= 0 || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == -1 && errno == ESRCH) {
      std::error_code e2;
      fs::remove(it->path(), e2);
    }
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
  temp_ = make_temp_name(target_);
  slot_ = register_temp(temp_);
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
  unregister_temp(slot_);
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
