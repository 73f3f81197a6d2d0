// Residency: where a streamed brick lives on the GPU, behind one interface with two backends:
//   residency_atlas.*   portable: page table + one 3D atlas texture of bricks with a 1-voxel apron
//   residency_sparse.*  hardware: one sparse-resident 3D image per level, pages bound in batches
// Slots are small integers handed out by BrickCache (brick_cache.h); a backend maps a slot to
// atlas coordinates or to bound sparse pages. Uploads always arrive as apron-sized blocks
// (SOKUDO_SLOT_X x _Y x _Z, R16 unorm) in a staging buffer; the sparse backend copies the interior.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace sokudo {

struct BrickKey {
  uint32_t t = 0, level = 0;
  uint64_t index = 0;
  bool operator==(const BrickKey&) const = default;
};
struct BrickKeyHash {
  size_t operator()(const BrickKey& k) const {
    return std::hash<uint64_t>()(k.index * 1000003ull ^ (uint64_t(k.level) << 48) ^ (uint64_t(k.t) << 32));
  }
};

struct StagedBrick {
  uint32_t slot = 0;
  BrickKey key;
  uint32_t brick[3] = {0, 0, 0};  // brick coordinates within its level
  VkDeviceSize staging_offset = 0;
};

class Residency {
 public:
  virtual ~Residency() = default;
  virtual const char* name() const = 0;
  virtual uint32_t capacity() const = 0;   // bricks that can be resident at once
  virtual uint64_t gpu_bytes() const = 0;  // device memory held now
  // Queues the upload of a staged brick into `slot` (binding pages first where needed). False
  // when its memory could not be allocated (sparse page pools, logged once by the backend): the
  // brick is not resident and the caller draws it from coarser levels.
  virtual bool place(const StagedBrick& b) = 0;
  // The brick leaves `slot`; sparse pages are unbound in the next batch.
  virtual void evict(uint32_t slot, const BrickKey& key, const uint32_t brick[3]) = 0;
  // Applies queued page binds (sparse: one batched vkQueueBindSparse, waited on a fence).
  // Returns the bricks placed since the last call that did not become resident (a bind that
  // failed for lack of memory, logged once by the backend); their uploads are dropped.
  virtual std::vector<BrickKey> flush_binds() = 0;
  // Records the queued copies from `staging` into cmd (before the ray march).
  virtual void record_uploads(VkCommandBuffer cmd, VkBuffer staging) = 0;
  // Image descriptors for SOKUDO_BIND_VOLUME (1 for the atlas, SOKUDO_MAX_LEVELS for sparse).
  virtual std::vector<VkDescriptorImageInfo> descriptors(VkSampler sampler) const = 0;
  // Atlas geometry for the shader: slots along x and y, and 1 / texel extent.
  virtual void atlas_geometry(uint32_t slots_xy[2], float inv_texels[3]) const = 0;
  // Whether bricks of several time steps can be resident at once (sparse images hold one).
  virtual bool multi_time() const = 0;
  // Whether filtering reads neighbouring bricks' texels from the same image (sparse), so the
  // neighbours of a sampled brick must be resident too; atlas slots carry their own apron.
  virtual bool contiguous() const = 0;
};

}  // namespace sokudo
