// BrickCache: which brick occupies which residency slot, with least-recently-seen eviction.
// Pure bookkeeping (no Vulkan), shared by both residency backends.
#pragma once

#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "player/residency.h"

namespace sokudo {

class BrickCache {
 public:
  explicit BrickCache(uint32_t capacity);

  uint32_t capacity() const { return uint32_t(slots_.size()); }
  uint32_t resident() const { return uint32_t(map_.size()); }
  std::optional<uint32_t> find(const BrickKey& k) const;
  void touch(uint32_t slot, uint64_t frame) { slots_[slot].last_seen = frame; }

  struct Allocation {
    uint32_t slot;
    std::optional<BrickKey> evicted;  // the brick that had the slot, if any
  };
  // A slot for k: a free one, else the least recently seen brick not seen at or after
  // `protect_from` (so bricks the current frame uses are never evicted). None when all are protected.
  std::optional<Allocation> allocate(const BrickKey& k, uint64_t frame, uint64_t protect_from);
  // Frees bricks not seen for more than max_age frames; returns (slot, key) of each.
  std::vector<std::pair<uint32_t, BrickKey>> evict_unseen(uint64_t frame, uint64_t max_age);
  // Frees every brick matching pred.
  template <typename Pred>
  std::vector<std::pair<uint32_t, BrickKey>> evict_if(Pred pred) {
    std::vector<std::pair<uint32_t, BrickKey>> out;
    for (uint32_t s = 0; s < slots_.size(); ++s)
      if (slots_[s].used && pred(slots_[s].key)) out.push_back({s, slots_[s].key}), release(s);
    return out;
  }
  const BrickKey* key_of(uint32_t slot) const { return slots_[slot].used ? &slots_[slot].key : nullptr; }

 private:
  void release(uint32_t s);
  struct Slot {
    BrickKey key;
    uint64_t last_seen = 0;
    bool used = false;
  };
  std::vector<Slot> slots_;
  std::vector<uint32_t> free_;
  std::unordered_map<BrickKey, uint32_t, BrickKeyHash> map_;
};

}  // namespace sokudo
