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
  /// Extra text drawn after the bar (e.g. "loss 0.012  PSNR 24.1 dB  20k rays/s").
  void set_note(std::string note) { note_ = std::move(note); }
  void finish();

 private:
  std::string label_, unit_, note_;
  std::size_t total_, done_ = 0;
  bool enabled_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace sd::tools
