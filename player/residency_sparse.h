// Hardware sparse residency: one sparse-resident R16 unorm 3D image per level, padded to whole
// bricks. Pages come from pooled allocations (SparsePageMap) and are bound in one batched
// vkQueueBindSparse per frame; a mip tail (an image smaller than one sparse block) is bound whole
// at creation. Filtering across brick borders is seamless because the image is contiguous.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "player/residency.h"
#include "player/sparse_page_map.h"
#include "player/vk_resources.h"

namespace sokudo {

class SparseResidency final : public Residency {
 public:
  // Why the device cannot run this backend, or "" when it can.
  static std::string unsupported_reason(const vk::Device& d);
  // grids: bricks along x, y, z of every level. max_bytes bounds the page pools and mip tails.
  static SparseResidency* create(const vk::Device& d, vk::MemoryTracker& t,
                                 const std::vector<std::array<uint32_t, 3>>& grids, uint64_t max_bytes,
                                 std::string* why);
  ~SparseResidency() override;

  const char* name() const override { return "sparse"; }
  uint32_t capacity() const override { return capacity_; }
  uint64_t gpu_bytes() const override;
  bool place(const StagedBrick& b) override;
  void evict(uint32_t slot, const BrickKey& key, const uint32_t brick[3]) override;
  std::vector<BrickKey> flush_binds() override;
  void record_uploads(VkCommandBuffer cmd, VkBuffer staging) override;
  std::vector<VkDescriptorImageInfo> descriptors(VkSampler sampler) const override;
  void atlas_geometry(uint32_t slots_xy[2], float inv[3]) const override;
  bool multi_time() const override { return false; }
  bool contiguous() const override { return true; }

 private:
  SparseResidency(const vk::Device& d, vk::MemoryTracker& t) : device_(d), tracker_(t) {}
  std::vector<BrickKey> unbind_failed_batch(const std::vector<SparseBind>& batch, VkResult r);
  const vk::Device& device_;
  vk::MemoryTracker& tracker_;
  struct Level {
    VkImage image = VK_NULL_HANDLE;
    VkImageView view = VK_NULL_HANDLE;
    VkExtent3D extent{};
    VkDeviceMemory tail = VK_NULL_HANDLE;
    uint64_t tail_bytes = 0;
  };
  std::vector<Level> levels_;
  std::unique_ptr<SparsePageMap> map_;
  std::vector<VkDeviceMemory> pools_;
  uint32_t memory_type_ = 0;
  uint32_t capacity_ = 0;
  bool initialised_ = false;
  VkFence fence_ = VK_NULL_HANDLE;
  std::vector<StagedBrick> pending_;
  bool logged_pool_failure_ = false, logged_bind_failure_ = false;
};

}  // namespace sokudo
