#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/memory.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>

namespace sd {

double available_memory_bytes() {
  double available = -1;
  {
    std::ifstream in("/proc/meminfo");
    std::string key, unit;
    double kb = 0;
    while (in >> key >> kb >> unit)
      if (key == "MemAvailable:") {
        available = kb * 1024;
        break;
      }
  }
  const double page = static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  if (available < 0) available = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * page;
  struct rlimit lim {};
  if (::getrlimit(RLIMIT_AS, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY) {
    double size = 0;  // the process's virtual size now: the first field of /proc/self/statm, in pages
    std::ifstream statm("/proc/self/statm");
    statm >> size;
    available = std::min(available, std::max(0.0, static_cast<double>(lim.rlim_cur) - size * page));
  }
  return available;
}

void check_memory(double need_bytes, const std::string& what) {
  const double available = available_memory_bytes();
  if (need_bytes > available)
    throw InvalidInput(what + ": needs about " + byte_size(need_bytes) + ", more than the " + byte_size(available) +
                       " of memory available");
}

}  // namespace sd
