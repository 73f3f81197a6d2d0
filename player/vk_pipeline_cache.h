// The VkPipelineCache kept on disk between launches, so that a second launch on the same device
// and driver skips what the driver can reuse of pipeline compilation.
//
// File: <dir>/pipelines-<vendor>-<device>-<driverVersion>-<pipelineCacheUUID>.bin, where <dir>
// is $XDG_CACHE_HOME/sokudo (else $HOME/.cache/sokudo). Its content is a 24-byte wrapper
// ("SOKPIPE1", payload size, FNV-1a 64 of the payload) around vkGetPipelineCacheData's bytes.
// A file that is short, damaged, or from another device or driver (the Vulkan header's vendor,
// device and UUID are checked before the driver sees a byte) is set aside with a note in the
// stats, the session starts with an empty cache, and the file is rewritten at the end. Writes go
// to a temporary file renamed into place, so concurrent launches never read a half-written one.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <string>
#include <vector>

#include "player/vk_device.h"

namespace sokudo::vk {

// The cache directory from the environment's values ("" when neither is set: no disk cache).
std::string pipeline_cache_dir(const char* xdg_cache_home, const char* home);
// The file name for this device and driver.
std::string pipeline_cache_file_name(const VkPhysicalDeviceProperties& props);

// The file's bytes for a pipeline cache payload, and back. unwrap_pipeline_cache() returns false
// with the reason when the file is not a payload for `props` (damaged, short, another device).
std::vector<uint8_t> wrap_pipeline_cache(const std::vector<uint8_t>& payload);
bool unwrap_pipeline_cache(const std::vector<uint8_t>& file, const VkPhysicalDeviceProperties& props,
                           std::vector<uint8_t>* payload, std::string* why);

// Creates d.pipelines.handle, seeded from the file in `dir` when it holds a valid cache
// (dir "": an in-memory cache only). Never fails the session: problems go to d.pipelines.state.
void open_pipeline_cache(Device& d, const std::string& dir);
// Writes the cache back when it holds more than it was loaded with; destroys the handle.
void close_pipeline_cache(Device& d);

// Pipeline creation through the cache, timed into d.pipelines.
VkPipeline create_compute_pipeline_cached(const Device& d, const VkComputePipelineCreateInfo& ci);
VkPipeline create_graphics_pipeline_cached(const Device& d, const VkGraphicsPipelineCreateInfo& ci);

}  // namespace sokudo::vk
