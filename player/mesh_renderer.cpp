#include "player/mesh_renderer.h"

#include <algorithm>
#include <array>
#include <cstring>

#include "formats/archive/mesh_view.h"
#include "meshlet_cull.spv.h"
#include "meshlet_frag.spv.h"
#include "meshlet_mesh.spv.h"
#include "meshlet_task.spv.h"
#include "meshlet_vert.spv.h"
#include "player/vk_check.h"
#include "player/vk_pipeline_cache.h"
#include "player/vk_shaders.h"
#include "shaders/config.h"

namespace sokudo {

namespace {

// std140 mirror of MeshViewParams in shaders/meshlet_common.glsl.
struct MeshViewStd140 {
  float view_proj[SOKUDO_MESH_MAX_VIEWS][16];
  float eye[SOKUDO_MESH_MAX_VIEWS][4];
  float forward[SOKUDO_MESH_MAX_VIEWS][4];
  float planes[SOKUDO_MESH_MAX_VIEWS][6][4];
  float palette[SOKUDO_MESH_PARTS_PALETTE][4];
  uint32_t counts[4];
  float scale[4];
  float frame[3][4];
};

// PageInfo in meshlet_common.glsl.
struct PageInfoStd430 {
  float anchor[4], base[4], qscale[4];
  uint32_t layout[4];
};
static_assert(sizeof(PageInfoStd430) == 64);

// Distinct, light enough for Phong shading to read; parts cycle through them.
constexpr float kPalette[SOKUDO_MESH_PARTS_PALETTE][3] = {
    {0.85f, 0.62f, 0.35f}, {0.40f, 0.65f, 0.90f}, {0.55f, 0.80f, 0.45f}, {0.90f, 0.45f, 0.50f},
    {0.75f, 0.60f, 0.90f}, {0.95f, 0.85f, 0.40f}, {0.45f, 0.85f, 0.85f}, {0.80f, 0.80f, 0.80f}};

// Specialization constants 0-4 of the meshlet shaders, in constant_id order.
struct Spec {
  int32_t q16, oct16, cull, write_position, multiview;
};
constexpr uint32_t kSpecCount = sizeof(Spec) / sizeof(int32_t);

VkSpecializationInfo spec_info(const Spec& s, VkSpecializationMapEntry (&e)[kSpecCount]) {
  for (uint32_t i = 0; i < kSpecCount; ++i) e[i] = {i, i * 4, 4};
  return VkSpecializationInfo{kSpecCount, e, sizeof(Spec), &s};
}

// The meshlet table, each record moved into scene space (the cull test and the draw work there).
// max_triangles rises to the largest meshlet's triangle count: the one indirect draw emits that
// many triangles per instance.
vk::Buffer create_meshlet_table(const vk::Device& d, vk::MemoryTracker& t, const MeshView& mesh, const SceneMap& map,
                                uint32_t& max_triangles) {
  const uint32_t nm = uint32_t(mesh.meshlets().size());
  vk::Buffer b = vk::create_host_buffer(d, t, std::max<uint64_t>(nm, 1) * 64, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  auto* mr = static_cast<sok::MeshletRecord*>(b.mapped);
  for (uint32_t i = 0; i < nm; ++i) {
    mr[i] = meshlet_in_scene(mesh.meshlets()[i], map);
    max_triangles = std::max<uint32_t>(max_triangles, mr[i].triangle_count);
  }
  return b;
}

// The page decoding rules, one PageInfo per page: its anchor in file space and in scene space,
// the scale from stored positions to scene units (q16 positions carry the page's own quantisation
// step) and where its normals and indices start.
vk::Buffer create_page_table(const vk::Device& d, vk::MemoryTracker& t, const MeshView& mesh, const SceneMap& map,
                             bool q16) {
  const uint32_t np = uint32_t(mesh.pages().size());
  vk::Buffer b = vk::create_host_buffer(d, t, std::max<uint64_t>(np, 1) * sizeof(PageInfoStd430),
                                        VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  auto* pi = static_cast<PageInfoStd430*>(b.mapped);
  for (uint32_t i = 0; i < np; ++i) {
    const auto& p = mesh.pages()[i];
    PageInfoStd430 info{};
    const glm::dvec3 anchor(p.box_min[0], p.box_min[1], p.box_min[2]);
    const glm::dvec3 base = map.to_scene(anchor);
    for (int k = 0; k < 3; ++k) {
      info.anchor[k] = p.box_min[k];
      info.base[k] = float(base[k]);
      // Rotated: the shader turns the model offset first, so only the q step stays per page.
      if (map.rotated())
        info.qscale[k] = q16 ? p.q_scale[k] : 1.f;
      else
        info.qscale[k] = float(q16 ? double(p.q_scale[k]) * map.scale[k] : map.scale[k]);
    }
    info.layout[0] = p.normals_offset / 4;
    info.layout[1] = p.indices_offset;
    pi[i] = info;
  }
  return b;
}

// The view uniforms, zeroed, with the parts palette in place. The counts and scale follow at the
// end of the constructor, the per-view matrices and planes in every record().
vk::Buffer create_view_ubo(const vk::Device& d, vk::MemoryTracker& t) {
  vk::Buffer b = vk::create_host_buffer(d, t, sizeof(MeshViewStd140), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT);
  auto* ubo = static_cast<MeshViewStd140*>(b.mapped);
  std::memset(ubo, 0, sizeof(*ubo));
  for (int i = 0; i < SOKUDO_MESH_PARTS_PALETTE; ++i)
    ubo->palette[i][0] = kPalette[i][0], ubo->palette[i][1] = kPalette[i][1], ubo->palette[i][2] = kPalette[i][2],
    ubo->palette[i][3] = 1;
  return b;
}

// The render pass's two external dependencies (dep arrives zeroed).
void target_dependencies(VkSubpassDependency (&dep)[2]) {
  // Earlier readers of the targets (ray march, copies) finish before this frame's writes...
  dep[0].srcSubpass = VK_SUBPASS_EXTERNAL;
  dep[0].dstSubpass = 0;
  dep[0].srcStageMask = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  dep[0].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT;
  dep[0].srcAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
  dep[0].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
  // ...and this frame's writes are visible to the ray march and to copies after the pass.
  dep[1].srcSubpass = 0;
  dep[1].dstSubpass = VK_SUBPASS_EXTERNAL;
  dep[1].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
  dep[1].dstStageMask = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  dep[1].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
  dep[1].dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
}

// One descriptor set for both pipelines: the view uniforms and the five storage tables, each
// bound whole. `buffers` is in binding order: view, meshlets, pages, slots, pool, draws.
vk::DescriptorSet create_descriptors(const vk::Device& d, bool mesh_shader, const std::array<VkBuffer, 6>& buffers) {
  VkShaderStageFlags all = VK_SHADER_STAGE_COMPUTE_BIT | VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
  if (mesh_shader) all |= VK_SHADER_STAGE_TASK_BIT_EXT | VK_SHADER_STAGE_MESH_BIT_EXT;
  VkDescriptorSetLayoutBinding b[6] = {
      {SOKUDO_MESH_BIND_VIEW, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, all, nullptr},
      {SOKUDO_MESH_BIND_MESHLETS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, all, nullptr},
      {SOKUDO_MESH_BIND_PAGES, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, all, nullptr},
      {SOKUDO_MESH_BIND_SLOTS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, all, nullptr},
      {SOKUDO_MESH_BIND_POOL, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, all, nullptr},
      {SOKUDO_MESH_BIND_DRAWS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, all, nullptr},
  };
  vk::DescriptorSet desc = vk::create_descriptor_set(d, b, 6);
  const VkDescriptorBufferInfo bi[6] = {{buffers[0], 0, VK_WHOLE_SIZE}, {buffers[1], 0, VK_WHOLE_SIZE},
                                        {buffers[2], 0, VK_WHOLE_SIZE}, {buffers[3], 0, VK_WHOLE_SIZE},
                                        {buffers[4], 0, VK_WHOLE_SIZE}, {buffers[5], 0, VK_WHOLE_SIZE}};
  std::vector<vk::Descriptor> w;
  for (uint32_t i = 0; i < 6; ++i) w.push_back({b[i].binding, b[i].descriptorType, &bi[i]});
  vk::write_descriptors(d, desc.set, w.data(), 6);
  return desc;
}

}  // namespace

uint64_t MeshRenderer::slot_bytes(const MeshView& mesh) {
  uint64_t m = 16;
  for (const auto& p : mesh.pages()) m = std::max<uint64_t>(m, p.decoded_size);
  return (m + 15) & ~uint64_t(15);
}

uint64_t MeshRenderer::fixed_bytes(const MeshView& mesh, uint32_t w, uint32_t h, uint32_t views, bool position) {
  const uint64_t meshlets = mesh.meshlets().size(), pages = mesh.pages().size();
  const uint64_t targets = uint64_t(w) * h * views * (4 + (position ? 16 : 0) + 4);
  return meshlets * 64 + pages * (64 + 4) + (meshlets * 4 + SOKUDO_MESH_DRAW_HEADER_BYTES) + sizeof(MeshViewStd140) +
         targets + 8 * 65536;
}

MeshRenderer::MeshRenderer(const vk::Device& d, vk::MemoryTracker& t, const MeshView& mesh, const SceneMap& map,
                           const Config& c)
    : device_(d),
      tracker_(t),
      mesh_(mesh),
      width_(c.width),
      height_(c.height),
      views_(c.views),
      cull_(c.cull),
      position_target_(c.position_target),
      mesh_shader_(c.mesh_shader) {
  const auto& prm = mesh.params();
  const uint32_t nm = uint32_t(mesh.meshlets().size()), np = uint32_t(mesh.pages().size());
  slot_bytes_ = slot_bytes(mesh);
  const uint64_t max_range = d.props.limits.maxStorageBufferRange;
  capacity_ = uint32_t(std::min<uint64_t>({np, c.pool_bytes / slot_bytes_, max_range / slot_bytes_}));
  if (capacity_ == 0) throw vk::VulkanError("mesh page pool: budget below one page", VK_ERROR_OUT_OF_DEVICE_MEMORY);

  // Tables: meshlets in scene space, page decoding rules, slots (all missing), the pool.
  meshlets_ = create_meshlet_table(d, t, mesh, map, max_triangles_);
  const bool q16 = prm.position_format == uint8_t(sok::PositionFormat::kQ16);
  pages_ = create_page_table(d, t, mesh, map, q16);
  slots_ = vk::create_host_buffer(d, t, std::max<uint64_t>(np, 1) * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  std::memset(slots_.mapped, 0xff, std::max<uint64_t>(np, 1) * 4);
  pool_ = vk::create_host_buffer(d, t, uint64_t(capacity_) * slot_bytes_, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  draws_ = vk::create_host_buffer(
      d, t, SOKUDO_MESH_DRAW_HEADER_BYTES + uint64_t(std::max<uint32_t>(nm, 1)) * 4,
      VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT);
  std::memset(draws_.mapped, 0, SOKUDO_MESH_DRAW_HEADER_BYTES);
  view_ubo_ = create_view_ubo(d, t);

  // Targets: colour (rgba8), scene position (rgba32f, w = 1 where a surface is; mixed scenes
  // only), depth.
  const VkImageUsageFlags color_use =
      VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
  color_ = vk::create_target(d, t, VK_FORMAT_R8G8B8A8_UNORM, width_, height_, views_, color_use);
  if (position_target_)
    position_ = vk::create_target(d, t, VK_FORMAT_R32G32B32A32_SFLOAT, width_, height_, views_,
                                  VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_STORAGE_BIT);
  depth_ = vk::create_target(d, t, VK_FORMAT_D32_SFLOAT, width_, height_, views_,
                             VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT);

  // Render pass and framebuffer over the targets, then one descriptor set for both pipelines.
  create_render_pass();
  desc_ = create_descriptors(
      d, mesh_shader_, {view_ubo_.buffer, meshlets_.buffer, pages_.buffer, slots_.buffer, pool_.buffer, draws_.buffer});

  // Pipelines, specialised for the page formats and culling.
  const Spec spec{q16 ? 1 : 0, prm.normal_format == uint8_t(sok::NormalFormat::kOct16) ? 1 : 0, cull_ ? 1 : 0,
                  position_target_ ? 1 : 0, views_ > 1 ? 1 : 0};
  VkSpecializationMapEntry entries[kSpecCount];
  const VkSpecializationInfo si = spec_info(spec, entries);
  create_pipelines(si);

  auto* ubo = static_cast<MeshViewStd140*>(view_ubo_.mapped);
  ubo->counts[0] = nm;
  ubo->counts[2] = uint32_t(slot_bytes_ / 4);
  ubo->counts[3] = map.isotropic() ? 1 : 0;
  for (int k = 0; k < 3; ++k) ubo->scale[k] = float(map.scale[k]);
  ubo->scale[3] = map.rotated() ? 1.f : 0.f;
  for (int col = 0; col < 3; ++col)
    for (int row = 0; row < 3; ++row) ubo->frame[col][row] = float(map.to_frame[col][row]);
}

// The constructor's steps that create Vulkan objects into members name the device `d`, as the
// constructor does, so VK_CHECK's message (which quotes the call) reads the same.

// Render pass: two colour attachments and depth, one subpass, multiview over the eyes; then the
// framebuffer over the targets. Without a position target depth takes attachment index 1.
void MeshRenderer::create_render_pass() {
  const vk::Device& d = device_;
  VkAttachmentDescription att[3] = {};
  for (auto& a : att) {
    a.samples = VK_SAMPLE_COUNT_1_BIT;
    a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    a.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    a.stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    a.stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    a.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    a.finalLayout = VK_IMAGE_LAYOUT_GENERAL;
  }
  const uint32_t colors = position_target_ ? 2 : 1, depth_index = colors;
  att[0].format = VK_FORMAT_R8G8B8A8_UNORM;
  att[1].format = VK_FORMAT_R32G32B32A32_SFLOAT;
  att[depth_index].format = VK_FORMAT_D32_SFLOAT;
  att[depth_index].storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
  att[depth_index].finalLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
  VkAttachmentReference cref[2] = {{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL},
                                   {1, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL}};
  VkAttachmentReference dref{depth_index, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
  VkSubpassDescription sub{};
  sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
  sub.colorAttachmentCount = colors;
  sub.pColorAttachments = cref;
  sub.pDepthStencilAttachment = &dref;
  VkSubpassDependency dep[2] = {};
  target_dependencies(dep);
  VkRenderPassCreateInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
  rp.attachmentCount = colors + 1;
  rp.pAttachments = att;
  rp.subpassCount = 1;
  rp.pSubpasses = &sub;
  rp.dependencyCount = 2;
  rp.pDependencies = dep;
  const uint32_t view_mask = (1u << views_) - 1u;
  VkRenderPassMultiviewCreateInfo mv{VK_STRUCTURE_TYPE_RENDER_PASS_MULTIVIEW_CREATE_INFO};
  mv.subpassCount = 1;
  mv.pViewMasks = &view_mask;
  mv.correlationMaskCount = 1;
  mv.pCorrelationMasks = &view_mask;
  if (views_ > 1) rp.pNext = &mv;
  VK_CHECK(vkCreateRenderPass(d.device, &rp, nullptr, &render_pass_));
  VkImageView views[3] = {color_.view, position_.view, depth_.view};
  if (!position_target_) views[1] = depth_.view;
  VkFramebufferCreateInfo fb{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
  fb.renderPass = render_pass_;
  fb.attachmentCount = colors + 1;
  fb.pAttachments = views;
  fb.width = width_, fb.height = height_, fb.layers = 1;
  VK_CHECK(vkCreateFramebuffer(d.device, &fb, nullptr, &framebuffer_));
}

// Shader modules and pipelines, all specialised by si. The mesh shader path draws with task +
// mesh + fragment stages; the portable path creates the cull compute pipeline, then draws with
// vertex + fragment. The fragment module is created first on both.
void MeshRenderer::create_pipelines(const VkSpecializationInfo& si) {
  const vk::Device& d = device_;
  frag_module_ = vk::create_shader_module(d, meshlet_frag_spv, sizeof(meshlet_frag_spv));
  VkPipelineShaderStageCreateInfo stages[3] = {};
  for (auto& st : stages)
    st.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, st.pName = "main", st.pSpecializationInfo = &si;
  uint32_t stage_count = 2;
  if (mesh_shader_) {
    draw_mesh_tasks_ =
        reinterpret_cast<PFN_vkCmdDrawMeshTasksEXT>(vkGetDeviceProcAddr(d.device, "vkCmdDrawMeshTasksEXT"));
    if (!draw_mesh_tasks_) throw vk::VulkanError("vkCmdDrawMeshTasksEXT not found", VK_ERROR_EXTENSION_NOT_PRESENT);
    task_module_ = vk::create_shader_module(d, meshlet_task_spv, sizeof(meshlet_task_spv));
    mesh_module_ = vk::create_shader_module(d, meshlet_mesh_spv, sizeof(meshlet_mesh_spv));
    stages[0].stage = VK_SHADER_STAGE_TASK_BIT_EXT, stages[0].module = task_module_;
    stages[1].stage = VK_SHADER_STAGE_MESH_BIT_EXT, stages[1].module = mesh_module_;
    stages[2].stage = VK_SHADER_STAGE_FRAGMENT_BIT, stages[2].module = frag_module_;
    stage_count = 3;
  } else {
    cull_module_ = vk::create_shader_module(d, meshlet_cull_spv, sizeof(meshlet_cull_spv));
    vert_module_ = vk::create_shader_module(d, meshlet_vert_spv, sizeof(meshlet_vert_spv));
    VkComputePipelineCreateInfo cci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO,
                 nullptr,
                 0,
                 VK_SHADER_STAGE_COMPUTE_BIT,
                 cull_module_,
                 "main",
                 &si};
    cci.layout = desc_.layout;
    cull_pipeline_ = vk::create_compute_pipeline_cached(d, cci);
    stages[0].stage = VK_SHADER_STAGE_VERTEX_BIT, stages[0].module = vert_module_;
    stages[1].stage = VK_SHADER_STAGE_FRAGMENT_BIT, stages[1].module = frag_module_;
  }
  create_draw_pipeline(stages, stage_count);
}

// The graphics pipeline's fixed-function state around the given stages: the whole target as
// viewport, back faces culled, depth tested and written, every colour attachment written unblended.
// The mesh shader path has no vertex input or input assembly.
void MeshRenderer::create_draw_pipeline(const VkPipelineShaderStageCreateInfo* stages, uint32_t stage_count) {
  const vk::Device& d = device_;
  const uint32_t colors = position_target_ ? 2 : 1;
  VkPipelineVertexInputStateCreateInfo vin{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
  VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
  ia.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
  VkViewport vp{0, 0, float(width_), float(height_), 0, 1};
  VkRect2D sc{{0, 0}, {width_, height_}};
  VkPipelineViewportStateCreateInfo vps{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
  vps.viewportCount = 1, vps.pViewports = &vp, vps.scissorCount = 1, vps.pScissors = &sc;
  VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
  rs.polygonMode = VK_POLYGON_MODE_FILL;
  // Back faces are never drawn, with or without --no-cull, so cone culling (which removes only
  // meshlets whose every triangle faces away) cannot change the picture. A triangle whose
  // right-hand normal points at the viewer has positive area by the Vulkan rule in this
  // camera's framebuffer (x = right, y = down, looking along right x down): counter-clockwise.
  rs.cullMode = VK_CULL_MODE_BACK_BIT;
  rs.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;
  rs.lineWidth = 1;
  VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
  ms.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
  VkPipelineDepthStencilStateCreateInfo ds{VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO};
  ds.depthTestEnable = VK_TRUE;
  ds.depthWriteEnable = VK_TRUE;
  ds.depthCompareOp = VK_COMPARE_OP_LESS;
  VkPipelineColorBlendAttachmentState blend[2] = {};
  for (auto& x : blend) x.colorWriteMask = 0xf;
  VkPipelineColorBlendStateCreateInfo cb{VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO};
  cb.attachmentCount = colors;
  cb.pAttachments = blend;
  VkGraphicsPipelineCreateInfo gp{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
  gp.stageCount = stage_count;
  gp.pStages = stages;
  gp.pVertexInputState = mesh_shader_ ? nullptr : &vin;
  gp.pInputAssemblyState = mesh_shader_ ? nullptr : &ia;
  gp.pViewportState = &vps;
  gp.pRasterizationState = &rs;
  gp.pMultisampleState = &ms;
  gp.pDepthStencilState = &ds;
  gp.pColorBlendState = &cb;
  gp.layout = desc_.layout;
  gp.renderPass = render_pass_;
  draw_pipeline_ = vk::create_graphics_pipeline_cached(d, gp);
}

MeshRenderer::~MeshRenderer() {
  VkDevice dev = device_.device;
  vkDeviceWaitIdle(dev);
  if (cull_pipeline_) vkDestroyPipeline(dev, cull_pipeline_, nullptr);
  vkDestroyPipeline(dev, draw_pipeline_, nullptr);
  for (auto m : {cull_module_, vert_module_, frag_module_, task_module_, mesh_module_})
    if (m) vkDestroyShaderModule(dev, m, nullptr);
  vk::destroy_descriptor_set(device_, desc_);
  vkDestroyFramebuffer(dev, framebuffer_, nullptr);
  vkDestroyRenderPass(dev, render_pass_, nullptr);
  for (auto* b : {&view_ubo_, &meshlets_, &pages_, &slots_, &pool_, &draws_}) vk::destroy_buffer(device_, tracker_, *b);
  for (auto* i : {&color_, &position_, &depth_}) vk::destroy_image(device_, tracker_, *i);
}

void MeshRenderer::place(uint32_t page, uint32_t slot, const std::vector<unsigned char>& bytes) {
  std::memcpy(static_cast<unsigned char*>(pool_.mapped) + uint64_t(slot) * slot_bytes_, bytes.data(),
              std::min<uint64_t>(bytes.size(), slot_bytes_));
  static_cast<uint32_t*>(slots_.mapped)[page] = slot;
}

void MeshRenderer::evict(uint32_t page) { static_cast<uint32_t*>(slots_.mapped)[page] = SOKUDO_MESH_NOT_RESIDENT; }

bool MeshRenderer::resident(uint32_t page) const {
  return static_cast<const uint32_t*>(slots_.mapped)[page] != SOKUDO_MESH_NOT_RESIDENT;
}

MeshRenderer::Counters MeshRenderer::counters() const {
  const auto* h = static_cast<const uint32_t*>(draws_.mapped);
  return {h[1], h[4]};  // instance count, triangles drawn
}

void MeshRenderer::record(VkCommandBuffer cmd, std::span<const MeshViewSetup> views) {
  auto* ubo = static_cast<MeshViewStd140*>(view_ubo_.mapped);
  ubo->counts[1] = uint32_t(std::min<size_t>(views.size(), views_));
  for (uint32_t v = 0; v < ubo->counts[1]; ++v) {
    const auto& s = views[v];
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) ubo->view_proj[v][c * 4 + r] = float(s.view_proj[c][r]);
    ubo->eye[v][0] = float(s.eye.x), ubo->eye[v][1] = float(s.eye.y), ubo->eye[v][2] = float(s.eye.z);
    ubo->eye[v][3] = s.ortho ? 1.f : 0.f;
    ubo->forward[v][0] = float(s.forward.x), ubo->forward[v][1] = float(s.forward.y),
    ubo->forward[v][2] = float(s.forward.z), ubo->forward[v][3] = 0;
    for (int p = 0; p < 6; ++p)
      for (int k = 0; k < 4; ++k) ubo->planes[v][p][k] = float(s.planes[size_t(p)][k]);
  }
  const uint32_t nm = ubo->counts[0];
  // The draw command (3 x the largest meshlet's triangles per instance, no instances yet) and the
  // triangle counter, then the cull pass appends the instances.
  const uint32_t header[8] = {3 * max_triangles_, 0, 0, 0, 0, 0, 0, 0};
  vkCmdUpdateBuffer(cmd, draws_.buffer, 0, sizeof(header), header);
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_INDIRECT_COMMAND_READ_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
  const VkPipelineStageFlags cull_stage =
      mesh_shader_ ? VK_PIPELINE_STAGE_TASK_SHADER_BIT_EXT : VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT, cull_stage, 0, 1, &mb,
                       0, nullptr, 0, nullptr);
  if (!mesh_shader_) {
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, cull_pipeline_);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, desc_.layout, 0, 1, &desc_.set, 0, nullptr);
    if (nm) vkCmdDispatch(cmd, (nm + SOKUDO_MESH_CULL_LOCAL - 1) / SOKUDO_MESH_CULL_LOCAL, 1, 1);
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_INDIRECT_COMMAND_READ_BIT | VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(
        cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
        VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT | VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | VK_PIPELINE_STAGE_HOST_BIT, 0, 1,
        &mb, 0, nullptr, 0, nullptr);
  }

  VkClearValue clear[3] = {};
  const uint32_t attachments = position_target_ ? 3 : 2;
  clear[attachments - 1].depthStencil = {1.0f, 0};
  VkRenderPassBeginInfo rb{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
  rb.renderPass = render_pass_;
  rb.framebuffer = framebuffer_;
  rb.renderArea = {{0, 0}, {width_, height_}};
  rb.clearValueCount = attachments;
  rb.pClearValues = clear;
  vkCmdBeginRenderPass(cmd, &rb, VK_SUBPASS_CONTENTS_INLINE);
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, draw_pipeline_);
  vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, desc_.layout, 0, 1, &desc_.set, 0, nullptr);
  if (nm && mesh_shader_)
    draw_mesh_tasks_(cmd, (nm + SOKUDO_MESH_TASK_GROUP - 1) / SOKUDO_MESH_TASK_GROUP, 1, 1);
  else if (nm)
    vkCmdDrawIndirect(cmd, draws_.buffer, 0, 1, 16);
  vkCmdEndRenderPass(cmd);
  if (mesh_shader_) {  // the task stage's counters, for stats
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TASK_SHADER_BIT_EXT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr,
                         0, nullptr);
  }
}

}  // namespace sokudo
