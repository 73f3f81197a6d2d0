// MeshRenderer: the portable meshlet draw path (no mesh shaders needed, runs on lavapipe).
//   1. a compute pass (shaders/meshlet_cull.comp.glsl) tests every meshlet whose page is resident
//      against each view's frustum and normal cone and appends the survivors to a list, counting
//      them into the instance count of one indirect draw;
//   2. a graphics pass issues that one draw (an instance per surviving meshlet), pulling vertices
//      from the resident pages (meshlet.vert.glsl), into a colour target, a scene-space position

// The hardware path (Config::mesh_shader) runs the same test in a task shader and emits each
// surviving meshlet from a mesh shader (meshlet.task.glsl, meshlet.mesh.glsl): no cull pass, no
// list, the same tables, pool, targets and fragment shader.
// Pages live in fixed-size slots of one pool buffer; which page has which slot is decided by the
// session's page cache (the same LRU bookkeeping as bricks), under the same memory tracker.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <span>
#include <vector>

#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "player/mesh_visibility.h"
#include "player/vk_resources.h"

namespace sokudo {

class MeshRenderer {
 public:
  struct Config {
    uint32_t width = 1, height = 1, views = 1;
    bool cull = true;
    bool position_target = true;  // mixed scenes: the ray marcher reads the surface positions
    bool mesh_shader = false;     // task + mesh shaders (VK_EXT_mesh_shader) instead of cull + draw
    uint64_t pool_bytes = 0;      // budget for resident pages
  };
  // Device memory besides the page pool (tables, targets, uniforms), with alignment slack.
  static uint64_t fixed_bytes(const MeshView& mesh, uint32_t width, uint32_t height, uint32_t views,
                              bool position_target);
  // Bytes of one page slot (the largest decoded page, 16-byte aligned).
  static uint64_t slot_bytes(const MeshView& mesh);

  MeshRenderer(const vk::Device& d, vk::MemoryTracker& t, const MeshView& mesh, const SceneMap& map, const Config& c);
  ~MeshRenderer();
  MeshRenderer(const MeshRenderer&) = delete;
  MeshRenderer& operator=(const MeshRenderer&) = delete;

  uint32_t capacity() const { return capacity_; }  // page slots
  // Copies a decoded page into its slot and marks it resident (between frames: the frame loop
  // waits for each submission, so the GPU is not reading the pool).
  void place(uint32_t page, uint32_t slot, const std::vector<unsigned char>& bytes);
  void evict(uint32_t page);
  bool resident(uint32_t page) const;

  // Records the cull pass and the draw; the colour and position targets end in GENERAL.
  void record(VkCommandBuffer cmd, std::span<const MeshViewSetup> views);
  struct Counters {
    uint32_t meshlets_drawn = 0, triangles_drawn = 0;
  };
  Counters counters() const;  // of the last completed submission

  const vk::Image& color() const { return color_; }
  const vk::Image& position() const { return position_; }
  uint32_t views() const { return views_; }

 private:
  const vk::Device& device_;
  vk::MemoryTracker& tracker_;
  const MeshView& mesh_;
  uint32_t width_, height_, views_, capacity_ = 0, max_triangles_ = 1;
  uint64_t slot_bytes_ = 0;
  bool cull_, position_target_;
  vk::Buffer view_ubo_, meshlets_, pages_, slots_, pool_, draws_;
  vk::Image color_, position_, depth_;
  VkRenderPass render_pass_ = VK_NULL_HANDLE;
  VkFramebuffer framebuffer_ = VK_NULL_HANDLE;
  vk::DescriptorSet desc_;  // set layout, pipeline layout, pool and the one set
  VkShaderModule cull_module_ = VK_NULL_HANDLE, vert_module_ = VK_NULL_HANDLE, frag_module_ = VK_NULL_HANDLE;
  VkShaderModule task_module_ = VK_NULL_HANDLE, mesh_module_ = VK_NULL_HANDLE;
  bool mesh_shader_ = false;
  PFN_vkCmdDrawMeshTasksEXT draw_mesh_tasks_ = nullptr;
  VkPipeline cull_pipeline_ = VK_NULL_HANDLE, draw_pipeline_ = VK_NULL_HANDLE;

  // Constructor steps, in the order it runs them (mesh_renderer.cpp).
  void create_render_pass();  // and the framebuffer
  void create_pipelines(const VkSpecializationInfo& si);
  void create_draw_pipeline(const VkPipelineShaderStageCreateInfo* stages, uint32_t stage_count);
};

}  // namespace sokudo
