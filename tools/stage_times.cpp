#include "tools/stage_times.h"

#include <algorithm>

namespace sokudo {

const char* stage_name(Stage s) {
  static const char* const names[kStageCount] = {"read",     "map",      "cut", "classify",
                                                 "compress", "checksum", "lod", "write"};
  return names[size_t(s)];
}

std::array<double, kStageCount> StageTimes::seconds() const {
  std::array<double, kStageCount> s{};
  for (size_t i = 0; i < kStageCount; ++i) s[i] = double(ns_[i].load(std::memory_order_relaxed)) * 1e-9;
  return s;
}

Stage bounding_stage(const std::array<double, kStageCount>& s, unsigned threads) {
  double pool = 0;
  size_t largest = size_t(Stage::kMap);
  for (size_t i = size_t(Stage::kMap); i < kStageCount; ++i) {
    pool += s[i];
    if (s[i] > s[largest]) largest = i;
  }
  return s[size_t(Stage::kRead)] >= pool / std::max(1u, threads) ? Stage::kRead : Stage(largest);
}

}  // namespace sokudo
