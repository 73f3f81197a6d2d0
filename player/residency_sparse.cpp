#include "player/residency_sparse.h"

#include <algorithm>
#include <cstdio>

#include "player/vk_check.h"
#include "shaders/config.h"

namespace sokudo {

namespace {
constexpr VkFormat kFormat = VK_FORMAT_R16_UNORM;
constexpr uint32_t kPagesPerPool = 64;  // at most 4 MiB pools of 64 KiB blocks
const uint32_t kBrickDims[3] = {SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z};

std::string address_space_reason(uint64_t need, uint64_t have) {
  return "the levels need " + std::to_string((need + (1 << 20) - 1) >> 20) +
         " MiB of sparse address space, the device has " + std::to_string(have >> 20) + " MiB";
}
}  // namespace

std::string SparseResidency::unsupported_reason(const vk::Device& d) {
  if (!d.features.sparseBinding) return "no sparseBinding";
  if (!d.features.sparseResidencyImage3D) return "no sparseResidencyImage3D";
  if (!d.queue_sparse) return "queue family has no sparse binding";
  uint32_t n = 0;
  vkGetPhysicalDeviceSparseImageFormatProperties(d.physical, kFormat, VK_IMAGE_TYPE_3D, VK_SAMPLE_COUNT_1_BIT,
                                                 VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT,
                                                 VK_IMAGE_TILING_OPTIMAL, &n, nullptr);
  if (n == 0) return "R16_UNORM 3D sparse images unsupported";
  std::vector<VkSparseImageFormatProperties> props(n);
  vkGetPhysicalDeviceSparseImageFormatProperties(d.physical, kFormat, VK_IMAGE_TYPE_3D, VK_SAMPLE_COUNT_1_BIT,
                                                 VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT,
                                                 VK_IMAGE_TILING_OPTIMAL, &n, props.data());
  const auto& g = props[0].imageGranularity;
  const uint32_t gr[3] = {g.width, g.height, g.depth};
  if (!SparsePageMap::granularity_divides(gr, kBrickDims))
    return "sparse granularity " + std::to_string(g.width) + "x" + std::to_string(g.height) + "x" +
           std::to_string(g.depth) + " does not divide the 64x32x32 brick";
  return "";
}

SparseResidency* SparseResidency::create(const vk::Device& d, vk::MemoryTracker& t,
                                         const std::vector<std::array<uint32_t, 3>>& grids, uint64_t max_bytes,
                                         std::string* why) {
  if (std::string r = unsupported_reason(d); !r.empty()) {
    *why = r;
    return nullptr;
  }
  // The level images' texels (R16, padded to whole bricks) must fit the sparse address space.
  const uint64_t limit = d.props.limits.sparseAddressSpaceSize;
  uint64_t texel_bytes = 0;
  for (size_t l = 0; l < grids.size() && l < SOKUDO_MAX_LEVELS; ++l)
    texel_bytes +=
        uint64_t(grids[l][0]) * grids[l][1] * grids[l][2] * SOKUDO_BRICK_X * SOKUDO_BRICK_Y * SOKUDO_BRICK_Z * 2;
  if (texel_bytes > limit) {
    *why = address_space_reason(texel_bytes, limit);
    return nullptr;
  }
  auto* s = new SparseResidency(d, t);
  uint32_t gran[3] = {0, 0, 0};
  uint64_t page_bytes = 0, tails = 0, address_space = 0;
  uint32_t type_bits = ~0u;
  for (size_t l = 0; l < grids.size() && l < SOKUDO_MAX_LEVELS; ++l) {
    Level lv;
    lv.extent = {grids[l][0] * SOKUDO_BRICK_X, grids[l][1] * SOKUDO_BRICK_Y, grids[l][2] * SOKUDO_BRICK_Z};
    VkImageCreateInfo ci{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    ci.flags = VK_IMAGE_CREATE_SPARSE_BINDING_BIT | VK_IMAGE_CREATE_SPARSE_RESIDENCY_BIT;
    ci.imageType = VK_IMAGE_TYPE_3D;
    ci.format = kFormat;
    ci.extent = lv.extent;
    ci.mipLevels = 1;
    ci.arrayLayers = 1;
    ci.samples = VK_SAMPLE_COUNT_1_BIT;
    ci.tiling = VK_IMAGE_TILING_OPTIMAL;
    ci.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    VK_CHECK(vkCreateImage(d.device, &ci, nullptr, &lv.image));
    VkMemoryRequirements req;
    vkGetImageMemoryRequirements(d.device, lv.image, &req);
    page_bytes = req.alignment;
    address_space += req.size;
    type_bits &= req.memoryTypeBits;
    uint32_t n = 0;
    vkGetImageSparseMemoryRequirements(d.device, lv.image, &n, nullptr);
    std::vector<VkSparseImageMemoryRequirements> sreq(n);
    vkGetImageSparseMemoryRequirements(d.device, lv.image, &n, sreq.data());
    if (n > 0) {
      const auto& g = sreq[0].formatProperties.imageGranularity;
      gran[0] = g.width, gran[1] = g.height, gran[2] = g.depth;
      if (sreq[0].imageMipTailFirstLod == 0) {  // the whole level is mip tail: bound whole below
        lv.tail_bytes = sreq[0].imageMipTailSize;
        tails += lv.tail_bytes;
      }
    }
    s->levels_.push_back(lv);
  }
  s->memory_type_ = vk::find_memory_type(d, type_bits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  if (!SparsePageMap::granularity_divides(gran, kBrickDims) || page_bytes == 0) {
    *why = "unexpected sparse granularity";
    delete s;
    return nullptr;
  }
  if (address_space > limit) {
    *why = address_space_reason(address_space, limit);
    delete s;
    return nullptr;
  }
  // Pools of whole bricks, at most kPagesPerPool pages, and small enough that the part of the
  // budget too small for one more pool is at most 1/16 of it.
  const uint32_t ppb = (SOKUDO_BRICK_X / gran[0]) * (SOKUDO_BRICK_Y / gran[1]) * (SOKUDO_BRICK_Z / gran[2]);
  const uint64_t room = max_bytes > tails ? max_bytes - tails : 0;
  uint32_t pool_pages = uint32_t(std::min<uint64_t>(kPagesPerPool, room / page_bytes / 16));
  pool_pages = std::max(pool_pages - pool_pages % ppb, room / page_bytes >= ppb ? ppb : 0u);
  if (pool_pages == 0) {
    *why = "the budget leaves " + std::to_string(room >> 10) + " KiB for sparse pages, less than one brick (" +
           std::to_string((ppb * page_bytes) >> 10) + " KiB)";
    delete s;
    return nullptr;
  }
  const uint32_t max_pools = uint32_t(room / (page_bytes * pool_pages));
  s->map_ = std::make_unique<SparsePageMap>(gran, kBrickDims, page_bytes, pool_pages, max_pools);
  s->capacity_ = s->map_->max_bricks();

  VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VK_CHECK(vkCreateFence(d.device, &fi, nullptr, &s->fence_));
  // Mip tails, bound whole once (opaque binds).
  std::vector<VkSparseMemoryBind> tail_binds(s->levels_.size());
  std::vector<VkSparseImageOpaqueMemoryBindInfo> opaque;
  for (size_t l = 0; l < s->levels_.size(); ++l) {
    auto& lv = s->levels_[l];
    if (!lv.tail_bytes) continue;
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = lv.tail_bytes;
    ai.memoryTypeIndex = s->memory_type_;
    VK_CHECK(vk::allocate_memory(d, ai, &lv.tail));
    t.add(lv.tail_bytes);
    tail_binds[l] = VkSparseMemoryBind{0, lv.tail_bytes, lv.tail, 0, 0};
    opaque.push_back({lv.image, 1, &tail_binds[l]});
  }
  if (!opaque.empty()) {
    VkBindSparseInfo bi{VK_STRUCTURE_TYPE_BIND_SPARSE_INFO};
    bi.imageOpaqueBindCount = uint32_t(opaque.size());
    bi.pImageOpaqueBinds = opaque.data();
    VK_CHECK(vkQueueBindSparse(d.queue, 1, &bi, s->fence_));
    VK_CHECK(vkWaitForFences(d.device, 1, &s->fence_, VK_TRUE, UINT64_MAX));
    VK_CHECK(vkResetFences(d.device, 1, &s->fence_));
  }
  for (auto& lv : s->levels_) lv.view = vk::create_view(d, lv.image, VK_IMAGE_TYPE_3D, kFormat);
  return s;
}

SparseResidency::~SparseResidency() {
  VkDevice dev = device_.device;
  vkDeviceWaitIdle(dev);
  for (auto& lv : levels_) {
    if (lv.view) vkDestroyImageView(dev, lv.view, nullptr);
    if (lv.image) vkDestroyImage(dev, lv.image, nullptr);
    if (lv.tail) vkFreeMemory(dev, lv.tail, nullptr), tracker_.sub(lv.tail_bytes);
  }
  for (auto m : pools_) vkFreeMemory(dev, m, nullptr), tracker_.sub(map_->pool_bytes());
  if (fence_) vkDestroyFence(dev, fence_, nullptr);
}

uint64_t SparseResidency::gpu_bytes() const {
  uint64_t b = pools_.size() * (map_ ? map_->pool_bytes() : 0);
  for (auto& lv : levels_) b += lv.tail_bytes;
  return b;
}

namespace {
// Out of memory is the one bind or allocation failure the player survives: the brick stays
// non-resident and rays use the coarser levels; anything else (a lost device) ends the run.
bool out_of_memory(VkResult r) { return r == VK_ERROR_OUT_OF_DEVICE_MEMORY || r == VK_ERROR_OUT_OF_HOST_MEMORY; }
}  // namespace

bool SparseResidency::place(const StagedBrick& b) {
  if (!map_->bind_brick(b.key.level, b.brick)) return false;  // cannot happen: capacity() bounds the slots
  while (pools_.size() < map_->pool_count()) {
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = map_->pool_bytes();
    ai.memoryTypeIndex = memory_type_;
    VkDeviceMemory m;
    const VkResult r = vk::allocate_memory(device_, ai, &m, true);
    if (r != VK_SUCCESS) {
      if (!out_of_memory(r)) vk::fail("vkAllocateMemory (sparse page pool)", r, __FILE__, __LINE__);
      if (!logged_pool_failure_)
        std::fprintf(stderr,
                     "sokudo-play: sparse page pool allocation failed (%s): bricks without pages are drawn "
                     "from coarser levels (logged once)\n",
                     vk::result_name(r));
      logged_pool_failure_ = true;
      map_->unbind_brick(b.key.level, b.brick);  // its pages go back; the pool is tried again later
      return false;
    }
    tracker_.add(ai.allocationSize);
    pools_.push_back(m);
  }
  pending_.push_back(b);
  return true;
}

void SparseResidency::evict(uint32_t, const BrickKey& key, const uint32_t brick[3]) {
  map_->unbind_brick(key.level, brick);
}

std::vector<BrickKey> SparseResidency::flush_binds() {
  auto batch = map_->take_batch();
  if (batch.empty()) return {};
  std::vector<std::vector<VkSparseImageMemoryBind>> per_level(levels_.size());
  bool binds_pages = false;
  for (const auto& s : batch) {
    binds_pages |= s.bind;
    VkSparseImageMemoryBind b{};
    b.subresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0};
    b.offset = {int32_t(s.offset[0]), int32_t(s.offset[1]), int32_t(s.offset[2])};
    b.extent = {s.extent[0], s.extent[1], s.extent[2]};
    b.memory = s.bind ? pools_[s.pool] : VK_NULL_HANDLE;
    b.memoryOffset = s.bind ? s.pool_offset : 0;
    per_level[s.level].push_back(b);
  }
  std::vector<VkSparseImageMemoryBindInfo> infos;
  for (size_t l = 0; l < levels_.size(); ++l)
    if (!per_level[l].empty()) infos.push_back({levels_[l].image, uint32_t(per_level[l].size()), per_level[l].data()});
  VkBindSparseInfo bi{VK_STRUCTURE_TYPE_BIND_SPARSE_INFO};
  bi.imageBindCount = uint32_t(infos.size());
  bi.pImageBinds = infos.data();
  const VkResult r = vk::queue_bind_sparse(device_, bi, fence_, binds_pages);
  if (r != VK_SUCCESS) {
    if (!out_of_memory(r)) vk::fail("vkQueueBindSparse", r, __FILE__, __LINE__);
    return unbind_failed_batch(batch, r);
  }
  VK_CHECK(vkWaitForFences(device_.device, 1, &fence_, VK_TRUE, UINT64_MAX));
  VK_CHECK(vkResetFences(device_.device, 1, &fence_));
  return {};
}

std::vector<BrickKey> SparseResidency::unbind_failed_batch(const std::vector<SparseBind>& batch, VkResult r) {
  // Nothing of the batch was applied: its unbinds (evicted bricks) are retried with the next
  // one, and the bricks placed for it give their pages back and are not drawn.
  map_->requeue_unbinds(batch);
  std::vector<BrickKey> failed;
  for (const auto& b : pending_) {
    map_->unbind_brick(b.key.level, b.brick);
    failed.push_back(b.key);
  }
  pending_.clear();
  if (!logged_bind_failure_)
    std::fprintf(stderr,
                 "sokudo-play: vkQueueBindSparse failed (%s): %zu brick(s) not bound, drawn from coarser "
                 "levels (logged once)\n",
                 vk::result_name(r), failed.size());
  logged_bind_failure_ = true;
  return failed;
}

void SparseResidency::record_uploads(VkCommandBuffer cmd, VkBuffer staging) {
  if (!initialised_) {
    for (auto& lv : levels_)
      vk::image_barrier(cmd, lv.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                        VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT,
                        VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    initialised_ = true;
  }
  if (pending_.empty()) return;
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_READ_BIT;
  mb.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0, nullptr,
                       0, nullptr);
  const VkDeviceSize interior =
      (uint64_t(SOKUDO_APRON) * SOKUDO_SLOT_X * SOKUDO_SLOT_Y + uint64_t(SOKUDO_APRON) * SOKUDO_SLOT_X + SOKUDO_APRON) *
      2;
  for (const auto& b : pending_) {
    VkBufferImageCopy c{};
    c.bufferOffset = b.staging_offset + interior;
    c.bufferRowLength = SOKUDO_SLOT_X;
    c.bufferImageHeight = SOKUDO_SLOT_Y;
    c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    c.imageOffset = {int32_t(b.brick[0] * SOKUDO_BRICK_X), int32_t(b.brick[1] * SOKUDO_BRICK_Y),
                     int32_t(b.brick[2] * SOKUDO_BRICK_Z)};
    c.imageExtent = {SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z};
    vkCmdCopyBufferToImage(cmd, staging, levels_[b.key.level].image, VK_IMAGE_LAYOUT_GENERAL, 1, &c);
  }
  mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &mb, 0, nullptr,
                       0, nullptr);
  pending_.clear();
}

std::vector<VkDescriptorImageInfo> SparseResidency::descriptors(VkSampler sampler) const {
  std::vector<VkDescriptorImageInfo> out(SOKUDO_MAX_LEVELS);
  for (size_t l = 0; l < out.size(); ++l)
    out[l] = {sampler, levels_[std::min(l, levels_.size() - 1)].view, VK_IMAGE_LAYOUT_GENERAL};
  return out;
}

void SparseResidency::atlas_geometry(uint32_t slots_xy[2], float inv[3]) const {
  // No atlas; the slot grid only names slots in page entries (and the per-slot data indexed by them).
  slots_xy[0] = slots_xy[1] = SOKUDO_SPARSE_SLOT_GRID;
  inv[0] = inv[1] = inv[2] = 1.0f;
}

}  // namespace sokudo
