// Bricks that repeat across time steps. Brick `entry` of step t draws exactly what the same brick
// of step t - 1 draws when its directory entry and those of its 26 neighbours (an atlas slot's
// apron, a sparse brick's filter reach) are the same in both steps: the same shared payload
// (tools/payload_sharing.h), or empty, or constant with the same value. Such a brick's slot key
// names the earliest step of that run, so 4D playback streams it once.
#pragma once

#include <cstdint>
#include <vector>

#include "formats/archive/volume_view.h"
#include "player/brick_visibility.h"

namespace sokudo {

class TimeSharing {
 public:
  explicit TimeSharing(const VolumeView& v) : v_(v) {}
  // The earliest step s <= t from which brick `entry` (of `layout`, any step's table: they share
  // the layout) is the same through t. Computed a step at a time, once.
  uint32_t source(const BrickTable& layout, uint32_t t, uint32_t entry);

 private:
  bool same_as_before(const BrickTable& layout, uint32_t t, uint32_t entry);

  const VolumeView& v_;
  std::vector<std::vector<uint32_t>> source_;  // [step][entry], steps 0 .. size-1 computed
  std::vector<uint32_t> around_;               // scratch: an entry's neighbours
};

}  // namespace sokudo
