// StageTimes: where a conversion spends its time, per stage, summed over the threads that ran it
// (thread-seconds), for `sokudo volume --profile` and --summary-json. Stages run concurrently
// (the reader on its own thread, the rest on the worker pool), so the stage that bounds the run
// is the reader when its time reaches the pool's work divided by the threads, else the largest
// pool stage. Timing costs two clock reads per brick and stage: nothing measurable.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>

namespace sokudo {

enum class Stage : uint8_t { kRead, kMap, kCut, kClassify, kCompress, kChecksum, kLod, kWrite };
inline constexpr size_t kStageCount = 8;
const char* stage_name(Stage s);  // "read", "map", ...

class StageTimes {
 public:
  void add(Stage s, std::chrono::steady_clock::duration d) {
    ns_[size_t(s)].fetch_add(uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(d).count()),
                             std::memory_order_relaxed);
  }
  std::array<double, kStageCount> seconds() const;

 private:
  std::array<std::atomic<uint64_t>, kStageCount> ns_{};
};

// Adds the time from construction to destruction to one stage.
class StageClock {
 public:
  StageClock(StageTimes& t, Stage s) : t_(t), s_(s), start_(std::chrono::steady_clock::now()) {}
  ~StageClock() { t_.add(s_, std::chrono::steady_clock::now() - start_); }
  StageClock(const StageClock&) = delete;
  StageClock& operator=(const StageClock&) = delete;

 private:
  StageTimes& t_;
  Stage s_;
  std::chrono::steady_clock::time_point start_;
};

// The stage that bounds a run of `threads` pool threads, from its thread-seconds.
Stage bounding_stage(const std::array<double, kStageCount>& seconds, unsigned threads);

}  // namespace sokudo
