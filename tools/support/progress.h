#pragma once
// Terminal progress bar for the tools: label, bar, count, rate and ETA on stderr, redrawn in
// place. Silent when stderr is not a terminal or when quiet.
#include <chrono>
#include <cstddef>
#include <string>

namespace sd::tools {

class Progress {
 public:
  Progress(std::string label, std::size_t total, bool quiet, std::string unit = "it");
  ~Progress();
  void update(std::size_t done);
  void tick() { update(done_ + 1); }
  void finish();

 private:
  std::string label_, unit_;
  std::size_t total_, done_ = 0;
  bool enabled_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace sd::tools
