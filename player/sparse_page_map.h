// SparsePageMap: the bookkeeping of the hardware sparse backend, free of Vulkan so it is unit
// tested without a GPU.
//  - brick -> pages: a 64x32x32 brick covers (64/gx)*(32/gy)*(32/gz) sparse blocks of the
//    image's granularity (64x32x32 is the standard block for 8-bit texels, 32x32x32 for 16-bit);
//  - pooled memory: pages come from pools of `pages_per_pool` blocks (one allocation each, never
//    one allocation per page), created lazily up to `max_pools`;
//  - batching: binds and unbinds queue up per level; take_batch() returns them with an unbind
//    followed by a bind of the same block folded into the bind, ready for one vkQueueBindSparse.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <tuple>
#include <vector>

namespace sokudo {

struct SparseBind {
  uint32_t level = 0;
  uint32_t offset[3] = {0, 0, 0};  // texel offset of the block in the level image
  uint32_t extent[3] = {0, 0, 0};  // the block's extent (granularity)
  bool bind = true;                // false: make the block non-resident
  uint32_t pool = 0;               // memory pool (valid when bind)
  uint64_t pool_offset = 0;        // byte offset in the pool (valid when bind)
};

class SparsePageMap {
 public:
  // granularity: the image's sparse block in texels; must divide the brick dims.
  SparsePageMap(const uint32_t granularity[3], const uint32_t brick[3], uint64_t page_bytes, uint32_t pages_per_pool,
                uint32_t max_pools);
  static bool granularity_divides(const uint32_t granularity[3], const uint32_t brick[3]);

  uint32_t pages_per_brick() const { return pages_per_brick_; }
  uint32_t pool_count() const { return pools_; }
  uint64_t pool_bytes() const { return page_bytes_ * pages_per_pool_; }
  uint32_t pages_in_use() const { return in_use_; }
  uint32_t max_bricks() const { return uint32_t(uint64_t(max_pools_) * pages_per_pool_ / pages_per_brick_); }

  // Binds memory pages to brick (bx, by, bz) of a level: false when the pools are exhausted.
  bool bind_brick(uint32_t level, const uint32_t brick[3]);
  // Returns the brick's pages to the free list and queues their unbind.
  void unbind_brick(uint32_t level, const uint32_t brick[3]);
  bool is_bound(uint32_t level, const uint32_t brick[3]) const;

  // Queued operations since the last call, folded: per block only the last operation survives.
  std::vector<SparseBind> take_batch();
  // A batch that was never applied: its unbinds are queued again (unless the block has a newer
  // operation queued), so the blocks they free do not stay bound to reused memory.
  void requeue_unbinds(const std::vector<SparseBind>& batch);

 private:
  using BlockKey = std::tuple<uint32_t, uint32_t, uint32_t, uint32_t>;  // level, x, y, z (texels)
  uint32_t gran_[3], brick_[3];
  uint64_t page_bytes_;
  uint32_t pages_per_pool_, max_pools_, pages_per_brick_;
  uint32_t pools_ = 0, in_use_ = 0;
  std::vector<std::pair<uint32_t, uint64_t>> free_;          // (pool, offset)
  std::map<BlockKey, std::pair<uint32_t, uint64_t>> bound_;  // block -> its memory
  std::map<BlockKey, SparseBind> queued_;
};

}  // namespace sokudo
