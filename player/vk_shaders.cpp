#include "player/vk_shaders.h"

#include "player/vk_check.h"
#include "player/vk_pipeline_cache.h"

namespace sokudo::vk {

VkShaderModule create_shader_module(const Device& d, const uint32_t* code, size_t bytes) {
  VkShaderModuleCreateInfo ci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  ci.codeSize = bytes;
  ci.pCode = code;
  VkShaderModule m;
  VK_CHECK(vkCreateShaderModule(d.device, &ci, nullptr, &m));
  return m;
}

VkPipeline create_compute_pipeline(const Device& d, VkPipelineLayout layout, VkShaderModule module, int32_t mode) {
  return create_compute_pipeline(d, layout, module, &mode, 1);
}

VkPipeline create_compute_pipeline(const Device& d, VkPipelineLayout layout, VkShaderModule module,
                                   const int32_t* values, uint32_t count) {
  VkSpecializationMapEntry entries[8];
  count = count > 8 ? 8 : count;
  for (uint32_t i = 0; i < count; ++i) entries[i] = {i, i * uint32_t(sizeof(int32_t)), sizeof(int32_t)};
  VkSpecializationInfo spec{count, entries, count * sizeof(int32_t), values};
  VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module;
  ci.stage.pName = "main";
  ci.stage.pSpecializationInfo = &spec;
  ci.layout = layout;
  return create_compute_pipeline_cached(d, ci);
}

}  // namespace sokudo::vk
