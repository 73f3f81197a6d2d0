// The Vulkan instance, physical device choice, logical device and queue.
// create_device() returns every rejected physical device with its reason on failure.
#pragma once

#include <vulkan/vulkan.h>

#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo::vk {

struct DeviceOptions {
  std::vector<const char*> instance_extensions;  // e.g. what GLFW needs for a surface
  bool swapchain = false;                        // enable VK_KHR_swapchain
  bool sparse = false;                           // enable sparse binding/residency where supported
  bool validation = false;                       // VK_LAYER_KHRONOS_validation when present
  std::string pipeline_cache_dir;                // where the pipeline cache persists ("": memory only)
};

// The device's pipeline cache (player/vk_pipeline_cache.h) and what pipeline creation has cost.
struct PipelineCacheState {
  VkPipelineCache handle = VK_NULL_HANDLE;
  std::string path;           // the file ("": not kept on disk)
  std::string state = "off";  // off | memory | new | loaded | rejected: <why>
  uint64_t loaded_bytes = 0;  // the payload the cache was seeded with
  // Counted by whoever creates a pipeline through a const Device& (one thread).
  mutable double create_ms = 0;
  mutable uint32_t created = 0;
};

struct Device {
  VkInstance instance = VK_NULL_HANDLE;
  VkPhysicalDevice physical = VK_NULL_HANDLE;
  VkDevice device = VK_NULL_HANDLE;
  VkQueue queue = VK_NULL_HANDLE;  // graphics + compute (+ sparse binding when enabled)
  uint32_t queue_family = 0;
  bool queue_sparse = false;  // the queue family supports sparse binding
  VkPhysicalDeviceProperties props{};
  std::string driver;  // driver name and version (Vulkan 1.2+), e.g. "llvmpipe Mesa 25.0.7 (LLVM 15.0.6)"
  VkPhysicalDeviceFeatures features{};  // as supported
  VkPhysicalDeviceMemoryProperties memory{};
  bool sparse_enabled = false;
  // Enabled where supported (Vulkan 1.1+ core features and extensions the mesh paths use).
  uint32_t api_version = VK_API_VERSION_1_1;
  bool multiview = false;            // VK_KHR_multiview (core 1.1): --stereo in one pass
  bool multi_draw_indirect = false;  // multiDrawIndirect + drawIndirectFirstInstance
  bool draw_indirect_count = false;  // vkCmdDrawIndirectCount (core 1.2)
  bool mesh_shader = false;          // VK_EXT_mesh_shader with task + mesh shaders
  bool mesh_shader_multiview = false;
  PipelineCacheState pipelines;
};

Result<Device> create_device(const DeviceOptions& options);
void destroy_device(Device& d);

}  // namespace sokudo::vk
