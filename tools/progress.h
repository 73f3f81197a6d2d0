// A progress bar on stderr (rate and ETA), drawn only when stderr is a terminal and not quiet.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace sokudo {

class ProgressBar {
 public:
  ProgressBar(std::string label, uint64_t bytes_per_unit, bool enabled);
  ~ProgressBar();
  void update(uint64_t done, uint64_t total);
  void finish();

 private:
  std::string label_;
  uint64_t bytes_per_unit_;
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace sokudo
