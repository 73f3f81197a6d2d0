#include "player/sparse_page_map.h"

#include <cassert>

namespace sokudo {

bool SparsePageMap::granularity_divides(const uint32_t g[3], const uint32_t b[3]) {
  for (int i = 0; i < 3; ++i)
    if (g[i] == 0 || b[i] % g[i] != 0) return false;
  return true;
}

SparsePageMap::SparsePageMap(const uint32_t g[3], const uint32_t b[3], uint64_t page_bytes, uint32_t pages_per_pool,
                             uint32_t max_pools)
    : page_bytes_(page_bytes), pages_per_pool_(pages_per_pool), max_pools_(max_pools) {
  assert(granularity_divides(g, b));
  for (int i = 0; i < 3; ++i) gran_[i] = g[i], brick_[i] = b[i];
  pages_per_brick_ = (b[0] / g[0]) * (b[1] / g[1]) * (b[2] / g[2]);
}

bool SparsePageMap::bind_brick(uint32_t level, const uint32_t brick[3]) {
  if (is_bound(level, brick)) return true;
  while (free_.size() < pages_per_brick_) {
    if (pools_ == max_pools_) return false;
    // A new pool; its pages go on the free list in reverse so they are used in address order.
    for (uint32_t p = pages_per_pool_; p-- > 0;) free_.push_back({pools_, uint64_t(p) * page_bytes_});
    ++pools_;
  }
  for (uint32_t z = 0; z < brick_[2]; z += gran_[2])
    for (uint32_t y = 0; y < brick_[1]; y += gran_[1])
      for (uint32_t x = 0; x < brick_[0]; x += gran_[0]) {
        auto mem = free_.back();
        free_.pop_back();
        SparseBind s;
        s.level = level;
        s.offset[0] = brick[0] * brick_[0] + x, s.offset[1] = brick[1] * brick_[1] + y,
        s.offset[2] = brick[2] * brick_[2] + z;
        for (int i = 0; i < 3; ++i) s.extent[i] = gran_[i];
        s.bind = true;
        s.pool = mem.first;
        s.pool_offset = mem.second;
        BlockKey k{level, s.offset[0], s.offset[1], s.offset[2]};
        bound_[k] = mem;
        queued_[k] = s;
        ++in_use_;
      }
  return true;
}

void SparsePageMap::unbind_brick(uint32_t level, const uint32_t brick[3]) {
  for (uint32_t z = 0; z < brick_[2]; z += gran_[2])
    for (uint32_t y = 0; y < brick_[1]; y += gran_[1])
      for (uint32_t x = 0; x < brick_[0]; x += gran_[0]) {
        BlockKey k{level, brick[0] * brick_[0] + x, brick[1] * brick_[1] + y, brick[2] * brick_[2] + z};
        auto it = bound_.find(k);
        if (it == bound_.end()) continue;
        free_.push_back(it->second);
        bound_.erase(it);
        --in_use_;
        SparseBind s;
        s.level = level;
        s.offset[0] = std::get<1>(k), s.offset[1] = std::get<2>(k), s.offset[2] = std::get<3>(k);
        for (int i = 0; i < 3; ++i) s.extent[i] = gran_[i];
        s.bind = false;
        queued_[k] = s;  // replaces a bind queued earlier in the same batch
      }
}

bool SparsePageMap::is_bound(uint32_t level, const uint32_t brick[3]) const {
  return bound_.count(BlockKey{level, brick[0] * brick_[0], brick[1] * brick_[1], brick[2] * brick_[2]}) != 0;
}

std::vector<SparseBind> SparsePageMap::take_batch() {
  std::vector<SparseBind> out;
  out.reserve(queued_.size());
  for (auto& [k, s] : queued_) out.push_back(s);
  queued_.clear();
  return out;
}

void SparsePageMap::requeue_unbinds(const std::vector<SparseBind>& batch) {
  for (const auto& s : batch) {
    if (s.bind) continue;
    BlockKey k{s.level, s.offset[0], s.offset[1], s.offset[2]};
    if (!bound_.count(k)) queued_.emplace(k, s);  // emplace: a newer queued operation wins
  }
}

}  // namespace sokudo
