#include "player/brick_cache.h"

#include <cassert>

namespace sokudo {

BrickCache::BrickCache(uint32_t capacity) : slots_(capacity) {
  free_.reserve(capacity);
  for (uint32_t s = capacity; s-- > 0;) free_.push_back(s);
}

std::optional<uint32_t> BrickCache::find(const BrickKey& k) const {
  auto it = map_.find(k);
  if (it == map_.end()) return std::nullopt;
  return it->second;
}

void BrickCache::release(uint32_t s) {
  map_.erase(slots_[s].key);
  slots_[s].used = false;
  free_.push_back(s);
}

std::optional<BrickCache::Allocation> BrickCache::allocate(const BrickKey& k, uint64_t frame, uint64_t protect_from) {
  assert(!map_.count(k));
  Allocation a{};
  if (free_.empty()) {
    uint32_t victim = UINT32_MAX;
    uint64_t oldest = UINT64_MAX;
    for (uint32_t s = 0; s < slots_.size(); ++s)
      if (slots_[s].used && slots_[s].last_seen < protect_from && slots_[s].last_seen < oldest)
        oldest = slots_[s].last_seen, victim = s;
    if (victim == UINT32_MAX) return std::nullopt;
    a.evicted = slots_[victim].key;
    release(victim);
  }
  a.slot = free_.back();
  free_.pop_back();
  slots_[a.slot] = Slot{k, frame, true};
  map_[k] = a.slot;
  return a;
}

std::vector<std::pair<uint32_t, BrickKey>> BrickCache::evict_unseen(uint64_t frame, uint64_t max_age) {
  std::vector<std::pair<uint32_t, BrickKey>> out;
  for (uint32_t s = 0; s < slots_.size(); ++s)
    if (slots_[s].used && slots_[s].last_seen + max_age < frame) out.push_back({s, slots_[s].key}), release(s);
  return out;
}

}  // namespace sokudo
