// Compute pipelines from embedded SPIR-V (built by CMake from shaders/*.glsl), specialised per
// render mode through specialization constant 0.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>

#include "player/vk_device.h"

namespace sokudo::vk {

VkShaderModule create_shader_module(const Device& d, const uint32_t* code, size_t bytes);
VkPipeline create_compute_pipeline(const Device& d, VkPipelineLayout layout, VkShaderModule module, int32_t mode);
// Specialization constants 0..count-1 set to spec[0..count-1].
VkPipeline create_compute_pipeline(const Device& d, VkPipelineLayout layout, VkShaderModule module, const int32_t* spec,
                                   uint32_t count);

}  // namespace sokudo::vk
