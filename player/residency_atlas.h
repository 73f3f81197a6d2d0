// Portable residency: one R16 unorm 3D atlas texture of brick slots, each slot the brick plus a
// 1-voxel apron copied from its neighbours, so hardware trilinear filtering is seamless across
// brick borders. Works without sparse residency or descriptor indexing (e.g. Mesa lavapipe).
// R16 rather than R8: lavapipe filters 8-bit formats in 8-bit fixed point (~2/255 error), 16-bit
// ones in float, which keeps MIP results within one grey level of a float reference.
#pragma once

#include <vector>

#include "player/residency.h"
#include "player/vk_resources.h"

namespace sokudo {

class AtlasResidency final : public Residency {
 public:
  // Sized to at most max_bytes of texels and at most max_bricks slots.
  static AtlasResidency* create(const vk::Device& d, vk::MemoryTracker& t, uint64_t max_bytes, uint64_t max_bricks);
  ~AtlasResidency() override;

  static uint64_t slot_bytes();
  const char* name() const override { return "atlas"; }
  uint32_t capacity() const override { return capacity_; }
  uint64_t gpu_bytes() const override { return image_.allocated; }
  bool place(const StagedBrick& b) override {
    pending_.push_back(b);
    return true;
  }
  void evict(uint32_t, const BrickKey&, const uint32_t[3]) override {}
  std::vector<BrickKey> flush_binds() override { return {}; }
  void record_uploads(VkCommandBuffer cmd, VkBuffer staging) override;
  std::vector<VkDescriptorImageInfo> descriptors(VkSampler sampler) const override;
  void atlas_geometry(uint32_t slots_xy[2], float inv_texels[3]) const override;
  bool multi_time() const override { return true; }
  bool contiguous() const override { return false; }

 private:
  AtlasResidency(const vk::Device& d, vk::MemoryTracker& t) : device_(d), tracker_(t) {}
  const vk::Device& device_;
  vk::MemoryTracker& tracker_;
  vk::Image image_;
  uint32_t slots_[3] = {0, 0, 0};
  uint32_t capacity_ = 0;
  bool initialised_ = false;
  std::vector<StagedBrick> pending_;
};

}  // namespace sokudo
