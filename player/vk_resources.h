// Buffers, images and their memory. Every device allocation the player makes goes through
// MemoryTracker so gpu_bytes_peak in --stats is the true peak of what was allocated.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <initializer_list>

#include "player/vk_device.h"

namespace sokudo::vk {

struct MemoryTracker {
  uint64_t current = 0;
  uint64_t peak = 0;
  void add(uint64_t b) {
    current += b;
    if (current > peak) peak = current;
  }
  void sub(uint64_t b) { current -= b; }
};

struct Buffer {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;
  VkDeviceSize size = 0, allocated = 0;
  void* mapped = nullptr;  // host-visible buffers stay mapped
};

struct Image {
  VkImage image = VK_NULL_HANDLE;
  VkDeviceMemory memory = VK_NULL_HANDLE;  // null for sparse images (pages bound separately)
  VkImageView view = VK_NULL_HANDLE;
  VkFormat format = VK_FORMAT_UNDEFINED;
  VkExtent3D extent{};
  VkDeviceSize allocated = 0;
};

uint32_t find_memory_type(const Device& d, uint32_t type_bits, VkMemoryPropertyFlags want);
// vkAllocateMemory and vkQueueBindSparse through the test-only fault injection
// (SOKUDO_PLAY_FAULT, vk_resources.cpp); page_pool: a sparse page pool (fault kind pool-oom).
VkResult allocate_memory(const Device& d, const VkMemoryAllocateInfo& ai, VkDeviceMemory* out, bool page_pool = false);
// binds_pages: the batch binds memory to some block (bind:N counts only those).
VkResult queue_bind_sparse(const Device& d, const VkBindSparseInfo& bi, VkFence fence, bool binds_pages);
// Host-visible, coherent, persistently mapped (staging, page table, feedback, uniforms).
Buffer create_host_buffer(const Device& d, MemoryTracker& t, VkDeviceSize size, VkBufferUsageFlags usage);
void destroy_buffer(const Device& d, MemoryTracker& t, Buffer& b);
// Device-local image (1D/2D/3D by extent) with a view.
Image create_image(const Device& d, MemoryTracker& t, VkImageType type, VkFormat format, VkExtent3D extent,
                   VkImageUsageFlags usage);
void destroy_image(const Device& d, MemoryTracker& t, Image& img);
// Device-local 2D render target with `layers` array layers (one per multiview view) and a
// 2D_ARRAY view of them all; depth formats get the depth aspect.
Image create_target(const Device& d, MemoryTracker& t, VkFormat format, uint32_t width, uint32_t height,
                    uint32_t layers, VkImageUsageFlags usage);
// Layout transition of every layer of a render target (colour or depth aspect by `aspect`).
void target_barrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, uint32_t layers, VkImageLayout from,
                    VkImageLayout to, VkAccessFlags src_access, VkAccessFlags dst_access,
                    VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage);
VkImageView create_view(const Device& d, VkImage image, VkImageType type, VkFormat format);

// One descriptor set, the pipeline layout made of it, and a pool sized for exactly that set.
struct DescriptorSet {
  VkDescriptorSetLayout set_layout = VK_NULL_HANDLE;
  VkPipelineLayout layout = VK_NULL_HANDLE;
  VkDescriptorPool pool = VK_NULL_HANDLE;
  VkDescriptorSet set = VK_NULL_HANDLE;
};
DescriptorSet create_descriptor_set(const Device& d, const VkDescriptorSetLayoutBinding* bindings, uint32_t count);
void destroy_descriptor_set(const Device& d, DescriptorSet& s);
// What one binding points at: `count` buffer infos or image infos (the other pointer null).
struct Descriptor {
  uint32_t binding;
  VkDescriptorType type;
  const VkDescriptorBufferInfo* buffers = nullptr;
  const VkDescriptorImageInfo* images = nullptr;
  uint32_t count = 1;
};
void write_descriptors(const Device& d, VkDescriptorSet set, const Descriptor* descriptors, uint32_t count);
inline void write_descriptors(const Device& d, VkDescriptorSet set, std::initializer_list<Descriptor> descriptors) {
  write_descriptors(d, set, descriptors.begin(), uint32_t(descriptors.size()));
}

// One-shot layout transition recorded into cmd (whole image, colour aspect).
void image_barrier(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to, VkAccessFlags src_access,
                   VkAccessFlags dst_access, VkPipelineStageFlags src_stage, VkPipelineStageFlags dst_stage);

// A command pool with one primary buffer and a fence: record, submit, wait.
struct Commands {
  VkCommandPool pool = VK_NULL_HANDLE;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  VkFence fence = VK_NULL_HANDLE;
};
Commands create_commands(const Device& d);
void destroy_commands(const Device& d, Commands& c);
void begin(const Device& d, Commands& c);
// Submits with optional semaphores and waits for the fence.
void submit_and_wait(const Device& d, Commands& c, VkSemaphore wait = VK_NULL_HANDLE,
                     VkPipelineStageFlags wait_stage = 0, VkSemaphore signal = VK_NULL_HANDLE);

}  // namespace sokudo::vk
