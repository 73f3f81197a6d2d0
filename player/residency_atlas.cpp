#include "player/residency_atlas.h"

#include <algorithm>
#include <memory>

#include "player/vk_check.h"
#include "shaders/config.h"

namespace sokudo {

uint64_t AtlasResidency::slot_bytes() { return uint64_t(SOKUDO_SLOT_X) * SOKUDO_SLOT_Y * SOKUDO_SLOT_Z * 2; }

AtlasResidency* AtlasResidency::create(const vk::Device& d, vk::MemoryTracker& t, uint64_t max_bytes,
                                       uint64_t max_bricks) {
  const uint32_t max_dim = d.props.limits.maxImageDimension3D;
  const uint64_t sx = max_dim / SOKUDO_SLOT_X, sy = max_dim / SOKUDO_SLOT_Y, sz = max_dim / SOKUDO_SLOT_Z;
  uint64_t n = std::min(max_bytes / slot_bytes(), max_bricks);
  for (;;) {
    if (n == 0) return nullptr;
    // The smallest slot grid holding n slots, then trimmed back under the byte limit.
    uint64_t nx = std::min(sx, n), ny = std::min(sy, (n + nx - 1) / nx),
             nz = std::min(sz, (n + nx * ny - 1) / (nx * ny));
    while (nx * ny * nz * slot_bytes() > max_bytes) {
      if (nz > 1)
        --nz;
      else if (ny > 1)
        --ny;
      else
        --nx;
    }
    if (nx * ny * nz == 0) return nullptr;
    std::unique_ptr<AtlasResidency> a(new AtlasResidency(d, t));  // freed if create_image throws
    a->slots_[0] = uint32_t(nx), a->slots_[1] = uint32_t(ny), a->slots_[2] = uint32_t(nz);
    a->capacity_ = uint32_t(nx * ny * nz);
    a->image_ =
        vk::create_image(d, t, VK_IMAGE_TYPE_3D, VK_FORMAT_R16_UNORM,
                         {uint32_t(nx * SOKUDO_SLOT_X), uint32_t(ny * SOKUDO_SLOT_Y), uint32_t(nz * SOKUDO_SLOT_Z)},
                         VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT);
    if (a->image_.allocated <= max_bytes) return a.release();
    // Tiling padding made it larger than allowed: shrink and retry.
    a.reset();
    n = n * 9 / 10;
  }
}

AtlasResidency::~AtlasResidency() { vk::destroy_image(device_, tracker_, image_); }

void AtlasResidency::record_uploads(VkCommandBuffer cmd, VkBuffer staging) {
  if (!initialised_) {
    vk::image_barrier(cmd, image_.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                      VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT,
                      VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    initialised_ = true;
  }
  if (pending_.empty()) return;
  std::vector<VkBufferImageCopy> copies;
  for (const auto& b : pending_) {
    VkBufferImageCopy c{};
    c.bufferOffset = b.staging_offset;
    c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    const uint32_t s = b.slot;
    c.imageOffset = {int32_t((s % slots_[0]) * SOKUDO_SLOT_X), int32_t(((s / slots_[0]) % slots_[1]) * SOKUDO_SLOT_Y),
                     int32_t((s / (slots_[0] * slots_[1])) * SOKUDO_SLOT_Z)};
    c.imageExtent = {SOKUDO_SLOT_X, SOKUDO_SLOT_Y, SOKUDO_SLOT_Z};
    copies.push_back(c);
  }
  vk::image_barrier(cmd, image_.image, VK_IMAGE_LAYOUT_GENERAL, VK_IMAGE_LAYOUT_GENERAL, VK_ACCESS_SHADER_READ_BIT,
                    VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
  vkCmdCopyBufferToImage(cmd, staging, image_.image, VK_IMAGE_LAYOUT_GENERAL, uint32_t(copies.size()), copies.data());
  vk::image_barrier(cmd, image_.image, VK_IMAGE_LAYOUT_GENERAL, VK_IMAGE_LAYOUT_GENERAL, VK_ACCESS_TRANSFER_WRITE_BIT,
                    VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
  pending_.clear();
}

std::vector<VkDescriptorImageInfo> AtlasResidency::descriptors(VkSampler sampler) const {
  return {VkDescriptorImageInfo{sampler, image_.view, VK_IMAGE_LAYOUT_GENERAL}};
}

void AtlasResidency::atlas_geometry(uint32_t slots_xy[2], float inv[3]) const {
  slots_xy[0] = slots_[0];
  slots_xy[1] = slots_[1];
  inv[0] = 1.0f / float(image_.extent.width);
  inv[1] = 1.0f / float(image_.extent.height);
  inv[2] = 1.0f / float(image_.extent.depth);
}

}  // namespace sokudo
