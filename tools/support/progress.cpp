#include "support/progress.h"

#include <unistd.h>

#include <cstdio>

namespace sd::tools {

Progress::Progress(std::string label, std::size_t total, bool quiet, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(!quiet && ::isatty(STDERR_FILENO)),
      start_(std::chrono::steady_clock::now()) {
  update(0);
}

Progress::~Progress() { finish(); }

void Progress::update(std::size_t done) {
  done_ = done;
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (done != 0 && done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const double secs = std::chrono::duration<double>(now - start_).count();
  const double rate = secs > 0 ? done / secs : 0.0;
  const double eta = rate > 0 && total_ > done ? (total_ - done) / rate : 0.0;
  const int width = 30;
  const int filled = total_ ? static_cast<int>(width * static_cast<double>(done) / total_) : width;
  std::string bar(filled, '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %zu/%zu  %.1f %s/s  ETA %.0fs  %s   ", label_.c_str(), bar.c_str(), done, total_,
               rate, unit_.c_str(), eta, note_.c_str());
  std::fflush(stderr);
}

void Progress::finish() {
  if (finished_) return;
  if (enabled_) {
    update(total_);
    std::fprintf(stderr, "\n");
  }
  finished_ = true;
}

}  // namespace sd::tools
