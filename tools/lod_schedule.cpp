#include "tools/lod_schedule.h"

#include <algorithm>
#include <cassert>

#include "formats/archive/archive_format.h"
#include "tools/lod_pyramid.h"

namespace sokudo {

LodSchedule::LodSchedule(const uint64_t dims0[3], uint32_t levels, uint32_t parts) : parts_(parts) {
  assert(levels >= 1 && parts >= 1);
  dims_.resize(levels);
  layers_.resize(levels);
  for (uint32_t k = 0; k < levels; ++k) {
    sokudo::level_dims(dims0, k, dims_[k].d);
    layers_[k] = (dims_[k].d[2] + sok::kBrickZ - 1) / sok::kBrickZ;
  }
  const uint64_t n0 = layers_[0];
  for (uint64_t L = 0; L < n0; ++L) {
    order_.push_back({0, L});
    for (uint32_t k = 1; k < levels; ++k) {
      const uint64_t span = uint64_t(1) << std::min<uint32_t>(k, 63);
      uint64_t j;
      if ((L + 1) % span == 0)
        j = (L + 1) / span - 1;
      else if (L == n0 - 1)
        j = layers_[k] - 1;
      else
        break;
      assert(j < layers_[k] && fire_point(k, j) == L);
      order_.push_back({k, j});
    }
  }
}

uint32_t LodSchedule::layer_depth(uint32_t level, uint64_t j) const {
  return uint32_t(std::min<uint64_t>(sok::kBrickZ, dims_[level].d[2] - j * sok::kBrickZ));
}

uint64_t LodSchedule::bricks_per_layer(uint32_t level) const {
  const uint64_t* d = dims_[level].d;
  return ((d[0] + sok::kBrickX - 1) / sok::kBrickX) * ((d[1] + sok::kBrickY - 1) / sok::kBrickY);
}

uint64_t LodSchedule::fire_point(uint32_t level, uint64_t j) const {
  const uint64_t n0 = layers_[0];
  if (level >= 63) return n0 - 1;
  const uint64_t span = uint64_t(1) << level;
  if (j + 1 > (n0 + span - 1) / span) return n0 - 1;
  return std::min((j + 1) * span, n0) - 1;
}

uint64_t LodSchedule::first_layer(uint32_t part) const {
  // Balanced contiguous ranges; 128-bit product so huge layer counts cannot overflow.
  return uint64_t((unsigned __int128)layers_[0] * part / parts_);
}

uint32_t LodSchedule::owner(uint32_t level, uint64_t j) const {
  const uint64_t L = fire_point(level, j);
  // Largest part p with first_layer(p) <= L.
  uint32_t lo = 0, hi = parts_ - 1;
  while (lo < hi) {
    const uint32_t mid = lo + (hi - lo + 1) / 2;
    if (first_layer(mid) <= L)
      lo = mid;
    else
      hi = mid - 1;
  }
  return lo;
}

uint32_t LodSchedule::child_count(uint32_t level, uint64_t j) const {
  assert(level >= 1);
  return 2 * j + 1 < layers_[level - 1] ? 2 : 1;
}

}  // namespace sokudo
