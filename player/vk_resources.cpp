#include "player/vk_resources.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "player/vk_check.h"

namespace sokudo::vk {

namespace {

// Test-only fault injection (tests/player/test_player_faults.cpp), read once per process:
// SOKUDO_PLAY_FAULT=oom:N makes the N-th device memory allocation made here and every later one
// fail with VK_ERROR_OUT_OF_DEVICE_MEMORY; SOKUDO_PLAY_FAULT=lost:N makes the N-th queue
// submission and every later one fail with VK_ERROR_DEVICE_LOST; pool-oom:N fails the N-th
// sparse page-pool allocation and every later one, bind:N the N-th vkQueueBindSparse that binds
// pages (not one that only unbinds), that one only (both VK_ERROR_OUT_OF_DEVICE_MEMORY; N counts
// from 1). The failures go through the same paths as real ones.
enum class FaultSite { kNone, kAllocation, kSubmit, kPoolAllocation, kBind };
struct InjectedFault {
  VkResult result = VK_SUCCESS;
  FaultSite site = FaultSite::kNone;
  uint64_t at = 0;
};

const InjectedFault& injected_fault() {
  static const InjectedFault fault = [] {
    InjectedFault f;
    const char* e = std::getenv("SOKUDO_PLAY_FAULT");
    if (!e) return f;
    const char* colon = std::strchr(e, ':');
    const std::string kind = colon ? std::string(e, colon) : std::string(e);
    f.at = colon ? std::strtoull(colon + 1, nullptr, 10) : 1;
    if (f.at == 0) f.at = 1;
    f.result = VK_ERROR_OUT_OF_DEVICE_MEMORY;
    if (kind == "oom") f.site = FaultSite::kAllocation;
    if (kind == "pool-oom") f.site = FaultSite::kPoolAllocation;
    if (kind == "bind") f.site = FaultSite::kBind;
    if (kind == "lost") f.site = FaultSite::kSubmit, f.result = VK_ERROR_DEVICE_LOST;
    if (f.site == FaultSite::kNone) f.result = VK_SUCCESS;
    return f;
  }();
  return fault;
}

std::atomic<uint64_t> g_allocations{0}, g_submits{0}, g_pool_allocations{0}, g_binds{0};

// Whether the fault fires at this call of `site` (`from_then_on`: also at every later call).
bool fault_fires(FaultSite site, std::atomic<uint64_t>& calls, bool from_then_on) {
  const InjectedFault& f = injected_fault();
  if (f.site != site) return false;
  const uint64_t n = ++calls;
  return from_then_on ? n >= f.at : n == f.at;
}

void queue_submit(const Device& d, const VkSubmitInfo& si, VkFence fence, int line) {
  VkResult r = fault_fires(FaultSite::kSubmit, g_submits, true) ? injected_fault().result
                                                                : vkQueueSubmit(d.queue, 1, &si, fence);
  if (r != VK_SUCCESS) fail("vkQueueSubmit", r, __FILE__, line);
}

}  // namespace

VkResult allocate_memory(const Device& d, const VkMemoryAllocateInfo& ai, VkDeviceMemory* out, bool page_pool) {
  if (page_pool ? fault_fires(FaultSite::kPoolAllocation, g_pool_allocations, true)
                : fault_fires(FaultSite::kAllocation, g_allocations, true))
    return injected_fault().result;
  return vkAllocateMemory(d.device, &ai, nullptr, out);
}

VkResult queue_bind_sparse(const Device& d, const VkBindSparseInfo& bi, VkFence fence, bool binds_pages) {
  if (binds_pages && fault_fires(FaultSite::kBind, g_binds, false)) return injected_fault().result;
  return vkQueueBindSparse(d.queue, 1, &bi, fence);
}

uint32_t find_memory_type(const Device& d, uint32_t bits, VkMemoryPropertyFlags want) {
  for (uint32_t i = 0; i < d.memory.memoryTypeCount; ++i)
    if ((bits & (1u << i)) && (d.memory.memoryTypes[i].propertyFlags & want) == want) return i;
  fail("find_memory_type", VK_ERROR_OUT_OF_DEVICE_MEMORY, __FILE__, __LINE__);
}

Buffer create_host_buffer(const Device& d, MemoryTracker& t, VkDeviceSize size, VkBufferUsageFlags usage) {
  Buffer b;
  b.size = size;
  VkBufferCreateInfo ci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  ci.size = size;
  ci.usage = usage;
  ci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  VK_CHECK(vkCreateBuffer(d.device, &ci, nullptr, &b.buffer));
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(d.device, b.buffer, &req);
  VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = find_memory_type(d, req.memoryTypeBits,
                                        VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
  if (VkResult r = allocate_memory(d, ai, &b.memory); r != VK_SUCCESS) {
    vkDestroyBuffer(d.device, b.buffer, nullptr);  // nothing of a failed buffer outlives the throw
    fail("vkAllocateMemory", r, __FILE__, __LINE__);
  }
  b.allocated = req.size;
  t.add(req.size);
  VK_CHECK(vkBindBufferMemory(d.device, b.buffer, b.memory, 0));
  VK_CHECK(vkMapMemory(d.device, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped));
  return b;
}

void destroy_buffer(const Device& d, MemoryTracker& t, Buffer& b) {
  if (b.buffer) vkDestroyBuffer(d.device, b.buffer, nullptr);
  if (b.memory) {
    vkFreeMemory(d.device, b.memory, nullptr);
    t.sub(b.allocated);
  }
  b = Buffer{};
}

VkImageView create_view(const Device& d, VkImage image, VkImageType type, VkFormat format) {
  VkImageViewCreateInfo vi{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  vi.image = image;
  vi.viewType = type == VK_IMAGE_TYPE_1D   ? VK_IMAGE_VIEW_TYPE_1D
                : type == VK_IMAGE_TYPE_2D ? VK_IMAGE_VIEW_TYPE_2D
                                           : VK_IMAGE_VIEW_TYPE_3D;
  vi.format = format;
  vi.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  VkImageView v;
  VK_CHECK(vkCreateImageView(d.device, &vi, nullptr, &v));
  return v;
}

namespace {

// Creates ci's image in device-local memory, bound and counted by the tracker.
Image create_bound_image(const Device& d, MemoryTracker& t, const VkImageCreateInfo& ci) {
  Image img;
  img.format = ci.format;
  img.extent = ci.extent;
  VK_CHECK(vkCreateImage(d.device, &ci, nullptr, &img.image));
  VkMemoryRequirements req;
  vkGetImageMemoryRequirements(d.device, img.image, &req);
  VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = find_memory_type(d, req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
  if (VkResult r = allocate_memory(d, ai, &img.memory); r != VK_SUCCESS) {
    vkDestroyImage(d.device, img.image, nullptr);
    fail("vkAllocateMemory", r, __FILE__, __LINE__);
  }
  img.allocated = req.size;
  t.add(req.size);
  VK_CHECK(vkBindImageMemory(d.device, img.image, img.memory, 0));
  return img;
}

VkImageCreateInfo image_info(VkImageType type, VkFormat format, VkExtent3D extent, uint32_t layers,
                             VkImageUsageFlags usage) {
  VkImageCreateInfo ci{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
  ci.imageType = type;
  ci.format = format;
  ci.extent = extent;
  ci.mipLevels = 1;
  ci.arrayLayers = layers;
  ci.samples = VK_SAMPLE_COUNT_1_BIT;
  ci.tiling = VK_IMAGE_TILING_OPTIMAL;
  ci.usage = usage;
  ci.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  return ci;
}

}  // namespace

Image create_image(const Device& d, MemoryTracker& t, VkImageType type, VkFormat format, VkExtent3D extent,
                   VkImageUsageFlags usage) {
  Image img = create_bound_image(d, t, image_info(type, format, extent, 1, usage));
  img.view = create_view(d, img.image, type, format);
  return img;
}

void destroy_image(const Device& d, MemoryTracker& t, Image& img) {
  if (img.view) vkDestroyImageView(d.device, img.view, nullptr);
  if (img.image) vkDestroyImage(d.device, img.image, nullptr);
  if (img.memory) {
    vkFreeMemory(d.device, img.memory, nullptr);
    t.sub(img.allocated);
  }
  img = Image{};
}

Image create_target(const Device& d, MemoryTracker& t, VkFormat format, uint32_t w, uint32_t h, uint32_t layers,
                    VkImageUsageFlags usage) {
  Image img = create_bound_image(d, t, image_info(VK_IMAGE_TYPE_2D, format, {w, h, 1}, layers, usage));
  const bool depth = format == VK_FORMAT_D32_SFLOAT || format == VK_FORMAT_D16_UNORM;
  VkImageViewCreateInfo vi{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  vi.image = img.image;
  vi.viewType = VK_IMAGE_VIEW_TYPE_2D_ARRAY;  // shaders read targets as image2DArray (a layer per eye)
  vi.format = format;
  vi.subresourceRange = {VkImageAspectFlags(depth ? VK_IMAGE_ASPECT_DEPTH_BIT : VK_IMAGE_ASPECT_COLOR_BIT), 0, 1, 0,
                         layers};
  VK_CHECK(vkCreateImageView(d.device, &vi, nullptr, &img.view));
  return img;
}

DescriptorSet create_descriptor_set(const Device& d, const VkDescriptorSetLayoutBinding* bindings, uint32_t count) {
  DescriptorSet s;
  VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  li.bindingCount = count;
  li.pBindings = bindings;
  VK_CHECK(vkCreateDescriptorSetLayout(d.device, &li, nullptr, &s.set_layout));
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &s.set_layout;
  VK_CHECK(vkCreatePipelineLayout(d.device, &pli, nullptr, &s.layout));
  // The pool holds exactly this one set: one size entry per descriptor type the bindings use.
  std::vector<VkDescriptorPoolSize> sizes;
  for (uint32_t i = 0; i < count; ++i) {
    auto it =
        std::find_if(sizes.begin(), sizes.end(), [&](const auto& z) { return z.type == bindings[i].descriptorType; });
    if (it == sizes.end())
      sizes.push_back({bindings[i].descriptorType, bindings[i].descriptorCount});
    else
      it->descriptorCount += bindings[i].descriptorCount;
  }
  VkDescriptorPoolCreateInfo pi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  pi.maxSets = 1;
  pi.poolSizeCount = uint32_t(sizes.size());
  pi.pPoolSizes = sizes.data();
  VK_CHECK(vkCreateDescriptorPool(d.device, &pi, nullptr, &s.pool));
  VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  ai.descriptorPool = s.pool;
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &s.set_layout;
  VK_CHECK(vkAllocateDescriptorSets(d.device, &ai, &s.set));
  return s;
}

void write_descriptors(const Device& d, VkDescriptorSet set, const Descriptor* descriptors, uint32_t count) {
  std::vector<VkWriteDescriptorSet> w;
  for (uint32_t i = 0; i < count; ++i) {
    const Descriptor& x = descriptors[i];
    VkWriteDescriptorSet ws{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    ws.dstSet = set;
    ws.dstBinding = x.binding;
    ws.descriptorCount = x.count;
    ws.descriptorType = x.type;
    ws.pBufferInfo = x.buffers;
    ws.pImageInfo = x.images;
    w.push_back(ws);
  }
  vkUpdateDescriptorSets(d.device, uint32_t(w.size()), w.data(), 0, nullptr);
}

void destroy_descriptor_set(const Device& d, DescriptorSet& s) {
  if (s.layout) vkDestroyPipelineLayout(d.device, s.layout, nullptr);
  if (s.pool) vkDestroyDescriptorPool(d.device, s.pool, nullptr);  // frees the set
  if (s.set_layout) vkDestroyDescriptorSetLayout(d.device, s.set_layout, nullptr);
  s = DescriptorSet{};
}

void target_barrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, uint32_t layers, VkImageLayout from,
                    VkImageLayout to, VkAccessFlags src_access, VkAccessFlags dst_access,
                    VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage) {
  VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  b.oldLayout = from;
  b.newLayout = to;
  b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = image;
  b.subresourceRange = {aspect, 0, 1, 0, layers};
  vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

void image_barrier(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to, VkAccessFlags src_access,
                   VkAccessFlags dst_access, VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage) {
  VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  b.srcAccessMask = src_access;
  b.dstAccessMask = dst_access;
  b.oldLayout = from;
  b.newLayout = to;
  b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = image;
  b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

Commands create_commands(const Device& d) {
  Commands c;
  VkCommandPoolCreateInfo pi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  pi.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
  pi.queueFamilyIndex = d.queue_family;
  VK_CHECK(vkCreateCommandPool(d.device, &pi, nullptr, &c.pool));
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = c.pool;
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  VK_CHECK(vkAllocateCommandBuffers(d.device, &ai, &c.cmd));
  VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VK_CHECK(vkCreateFence(d.device, &fi, nullptr, &c.fence));
  return c;
}

void destroy_commands(const Device& d, Commands& c) {
  if (c.fence) vkDestroyFence(d.device, c.fence, nullptr);
  if (c.pool) vkDestroyCommandPool(d.device, c.pool, nullptr);
  c = Commands{};
}

void begin(const Device&, Commands& c) {
  VK_CHECK(vkResetCommandBuffer(c.cmd, 0));
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  VK_CHECK(vkBeginCommandBuffer(c.cmd, &bi));
}

void submit_and_wait(const Device& d, Commands& c, VkSemaphore wait, VkPipelineStageFlags wait_stage,
                     VkSemaphore signal) {
  VK_CHECK(vkEndCommandBuffer(c.cmd));
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &c.cmd;
  if (wait) {
    si.waitSemaphoreCount = 1;
    si.pWaitSemaphores = &wait;
    si.pWaitDstStageMask = &wait_stage;
  }
  if (signal) {
    si.signalSemaphoreCount = 1;
    si.pSignalSemaphores = &signal;
  }
  queue_submit(d, si, c.fence, __LINE__);
  VK_CHECK(vkWaitForFences(d.device, 1, &c.fence, VK_TRUE, UINT64_MAX));
  VK_CHECK(vkResetFences(d.device, 1, &c.fence));
}

}  // namespace sokudo::vk
