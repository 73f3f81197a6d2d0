#include "player/volume_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <tuple>

#include "player/vk_check.h"
#include "player/vk_shaders.h"
#include "raymarch_atlas.spv.h"
#include "raymarch_sparse.spv.h"
#include "shaders/config.h"

namespace sokudo {

namespace {

// std140 mirror of FrameParams in raymarch.comp.glsl.
struct alignas(16) FrameParamsStd140 {
  float eye[4], corner[4], du[4], dv[4], forward[4], dims[4], clip_lo[4], clip_hi[4], atlas_inv[4];
  uint32_t atlas_slots[4];
  float value_map[4];
  float cells[4];
  float content_lo[4], content_hi[4];
  float world[4], light[4];
  uint32_t level_grid[SOKUDO_MAX_LEVELS][4];
  float level_scale[SOKUDO_MAX_LEVELS][4];
  float level_content_lo[SOKUDO_MAX_LEVELS][4], level_content_hi[SOKUDO_MAX_LEVELS][4];
};

constexpr uint64_t kLutTexels = uint64_t(SOKUDO_LUT_SIZE) * SOKUDO_LUT_ROWS;
constexpr uint64_t kLutBytes = kLutTexels * 16;

void put(float* d, const glm::dvec3& v, double w) {
  d[0] = float(v.x), d[1] = float(v.y), d[2] = float(v.z), d[3] = float(w);
}

}  // namespace

uint64_t VolumeRenderer::fixed_bytes(uint64_t entries, uint32_t w, uint32_t h) {
  // Output image + page table + feedback + uniforms + LUT and its staging + the 1x1 mesh
  // placeholders, with allowance for alignment.
  return uint64_t(w) * h * 4 + 2 * 65536 + entries * 4 * 3 + 4 + sizeof(FrameParamsStd140) + kLutBytes * 2 + 6 * 65536;
}

VolumeRenderer::VolumeRenderer(const vk::Device& d, vk::MemoryTracker& t, Residency& residency, bool sparse_shader,
                               uint32_t entries, uint32_t w, uint32_t h, VkImageView mesh_color, VkImageView mesh_pos)
    : device_(d), tracker_(t), residency_(residency), width_(w), height_(h), entries_(entries) {
  volume_descriptors_ = sparse_shader ? SOKUDO_MAX_LEVELS : 1;
  VkDescriptorSetLayoutBinding b[11] = {
      {SOKUDO_BIND_FRAME, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_PAGES, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_FEEDBACK, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_LUT, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_OUTPUT, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_VOLUME, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, volume_descriptors_, VK_SHADER_STAGE_COMPUTE_BIT,
       nullptr},
      {SOKUDO_BIND_MESH_COLOR, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_MESH_POS, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_BRICK_MAX, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_CELLS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {SOKUDO_BIND_RAYS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
  };
  desc_ = vk::create_descriptor_set(d, b, 11);
  module_ = sparse_shader ? vk::create_shader_module(d, raymarch_sparse_spv, sizeof(raymarch_sparse_spv))
                          : vk::create_shader_module(d, raymarch_atlas_spv, sizeof(raymarch_atlas_spv));
  has_mesh_ = mesh_color != VK_NULL_HANDLE;  // pipelines: created on first use (pipeline())

  VkSamplerCreateInfo si{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
  si.magFilter = si.minFilter = VK_FILTER_LINEAR;
  si.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
  si.addressModeU = si.addressModeV = si.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
  si.maxLod = 0;
  VK_CHECK(vkCreateSampler(d.device, &si, nullptr, &volume_sampler_));
  VK_CHECK(vkCreateSampler(d.device, &si, nullptr, &lut_sampler_));

  // Also bound as a storage buffer (SOKUDO_BIND_RAYS) for the camera's vectors: see raymarch.comp.glsl.
  uniforms_ = vk::create_host_buffer(d, t, sizeof(FrameParamsStd140),
                                     VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  pages_ = vk::create_host_buffer(d, t, uint64_t(entries) * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  maxes_ = vk::create_host_buffer(d, t, uint64_t(entries) * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  std::memset(maxes_.mapped, 0xff, entries * 4ull);
  cells_ = vk::create_host_buffer(d, t, cell_bytes(residency.capacity()), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  cell_slots_ = residency.capacity();
  // Full range until a brick's own ranges arrive: never skipped.
  for (uint32_t slot = 0; slot < cell_slots_; ++slot) set_cells(slot, {});
  feedback_ = vk::create_host_buffer(d, t, uint64_t(entries) * 4 + 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  std::memset(pages_.mapped, 0, entries * 4ull);
  clear_feedback();
  lut_staging_ = vk::create_host_buffer(d, t, kLutBytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
  lut_ = vk::create_image(d, t, VK_IMAGE_TYPE_1D, VK_FORMAT_R32G32B32A32_SFLOAT, {uint32_t(kLutTexels), 1, 1},
                          VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT);
  output_ =
      vk::create_image(d, t, VK_IMAGE_TYPE_2D, VK_FORMAT_R8G8B8A8_UNORM, {w, h, 1},
                       VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT);
  if (!mesh_color || !mesh_pos) {
    placeholder_color_ = vk::create_target(d, t, VK_FORMAT_R8G8B8A8_UNORM, 1, 1, 1, VK_IMAGE_USAGE_STORAGE_BIT);
    placeholder_pos_ = vk::create_target(d, t, VK_FORMAT_R32G32B32A32_SFLOAT, 1, 1, 1, VK_IMAGE_USAGE_STORAGE_BIT);
    mesh_color = placeholder_color_.view;
    mesh_pos = placeholder_pos_.view;
  }

  VkDescriptorBufferInfo mxb{maxes_.buffer, 0, VK_WHOLE_SIZE}, cb{cells_.buffer, 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo ub{uniforms_.buffer, 0, VK_WHOLE_SIZE}, pb{pages_.buffer, 0, VK_WHOLE_SIZE},
      fb{feedback_.buffer, 0, VK_WHOLE_SIZE};
  VkDescriptorImageInfo lutinfo{lut_sampler_, lut_.view, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
  VkDescriptorImageInfo outinfo{VK_NULL_HANDLE, output_.view, VK_IMAGE_LAYOUT_GENERAL};
  auto vol = residency_.descriptors(volume_sampler_);
  VkDescriptorImageInfo mcinfo{VK_NULL_HANDLE, mesh_color, VK_IMAGE_LAYOUT_GENERAL};
  VkDescriptorImageInfo mpinfo{VK_NULL_HANDLE, mesh_pos, VK_IMAGE_LAYOUT_GENERAL};
  vk::write_descriptors(
      d, desc_.set,
      {{SOKUDO_BIND_FRAME, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, &ub},
       {SOKUDO_BIND_PAGES, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &pb},
       {SOKUDO_BIND_FEEDBACK, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &fb},
       {SOKUDO_BIND_LUT, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, nullptr, &lutinfo},
       {SOKUDO_BIND_OUTPUT, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, nullptr, &outinfo},
       {SOKUDO_BIND_VOLUME, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, nullptr, vol.data(), uint32_t(vol.size())},
       {SOKUDO_BIND_MESH_COLOR, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, nullptr, &mcinfo},
       {SOKUDO_BIND_MESH_POS, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, nullptr, &mpinfo},
       {SOKUDO_BIND_BRICK_MAX, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &mxb},
       {SOKUDO_BIND_CELLS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &cb},
       {SOKUDO_BIND_RAYS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &ub}});
}

VolumeRenderer::~VolumeRenderer() {
  VkDevice dev = device_.device;
  vkDeviceWaitIdle(dev);
  for (auto& pm : pipelines_)
    for (auto& ps : pm)
      for (auto& pa : ps)
        for (auto p : pa)
          if (p) vkDestroyPipeline(dev, p, nullptr);
  vkDestroyShaderModule(dev, module_, nullptr);
  vk::destroy_descriptor_set(device_, desc_);
  vkDestroySampler(dev, volume_sampler_, nullptr);
  vkDestroySampler(dev, lut_sampler_, nullptr);
  for (auto* b : {&uniforms_, &pages_, &maxes_, &cells_, &feedback_, &lut_staging_})
    vk::destroy_buffer(device_, tracker_, *b);
  vk::destroy_image(device_, tracker_, lut_);
  vk::destroy_image(device_, tracker_, output_);
  vk::destroy_image(device_, tracker_, placeholder_color_);
  vk::destroy_image(device_, tracker_, placeholder_pos_);
}

VkPipeline VolumeRenderer::pipeline(int mode, bool mesh, bool shade, bool anisotropic) {
  // Each mode (lit or not) is its own specialised pipeline, compiled when first drawn: a session
  // pays only for the ones it shows (a CPU device compiles each for about as long as it draws a frame).
  shade = shade && mode != SOKUDO_MODE_MIP;
  anisotropic = anisotropic && mode == SOKUDO_MODE_DVR;  // only dvr's opacity depends on it
  VkPipeline& p = pipelines_[mode][mesh ? 1 : 0][shade ? 1 : 0][anisotropic ? 1 : 0];
  if (!p) {
    const int32_t spec[4] = {mode, mesh ? 1 : 0, shade ? 1 : 0, anisotropic ? 1 : 0};
    p = vk::create_compute_pipeline(device_, desc_.layout, module_, spec, 4);
  }
  return p;
}

uint64_t VolumeRenderer::cell_bytes(uint32_t slots) { return uint64_t(slots) * SOKUDO_CELL_RECORD * 4; }

void VolumeRenderer::set_cells(uint32_t slot, const std::vector<uint32_t>& ranges) {
  uint32_t* rec = static_cast<uint32_t*>(cells_.mapped) + uint64_t(slot) * SOKUDO_CELL_RECORD;
  if (ranges.size() == SOKUDO_CELL_RECORD)
    std::memcpy(rec, ranges.data(), SOKUDO_CELL_RECORD * 4);
  else {
    std::fill_n(rec, SOKUDO_CELL_RUNS, 0xffff0000u);                  // full ranges: never leapt
    std::fill_n(rec + SOKUDO_CELL_RUNS, SOKUDO_CELLS_PER_BRICK, 0u);  // and no runs
  }
}

void VolumeRenderer::clear_feedback() { std::memset(feedback_.mapped, 0, entries_ * 4ull + 4); }

void VolumeRenderer::set_transfer_function(const TransferFunction& tf, double step) {
  // Row L: the colours, and the opacity of a sample standing for step * 2^L voxels (Engel et al.,
  // opacity correction), with the loop's clamp of an entry's alpha below 1.
  static_assert(SOKUDO_LUT_SIZE == std::tuple_size<decltype(tf.rgba)>::value, "one LUT entry per TF entry");
  float* out = static_cast<float*>(lut_staging_.mapped);
  for (int L = 0; L < SOKUDO_LUT_ROWS; ++L) {
    const double exponent = step * std::ldexp(1.0, L);
    for (const auto& e : tf.rgba) {
      const double a = std::clamp(double(e[3]), 0.0, 0.9999);
      out[0] = e[0], out[1] = e[1], out[2] = e[2];
      out[3] = float(1.0 - std::pow(1.0 - a, exponent));
      out += 4;
    }
  }
  lut_dirty_ = true;
}

void VolumeRenderer::clear_output(VkCommandBuffer cmd, int mode) {
  // After the last frame's march and readback copy; before this frame's march.
  vk::image_barrier(cmd, output_.image, VK_IMAGE_LAYOUT_GENERAL, VK_IMAGE_LAYOUT_GENERAL,
                    VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                    VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                    VK_PIPELINE_STAGE_TRANSFER_BIT);
  VkClearColorValue miss{};
  miss.float32[3] = mode == SOKUDO_MODE_MIP ? 1.0f : 0.0f;  // mip writes opaque black, dvr and iso nothing
  const VkImageSubresourceRange all{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  vkCmdClearColorImage(cmd, output_.image, VK_IMAGE_LAYOUT_GENERAL, &miss, 1, &all);
  vk::image_barrier(cmd, output_.image, VK_IMAGE_LAYOUT_GENERAL, VK_IMAGE_LAYOUT_GENERAL, VK_ACCESS_TRANSFER_WRITE_BIT,
                    VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
}

void VolumeRenderer::record(VkCommandBuffer cmd, int mode, const RaySetup& r, const FrameUniforms& u, int mesh_layer,
                            bool one_group) {
  if (!initialised_) {
    vk::image_barrier(cmd, output_.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                      VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT,
                      VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    for (auto* img : {&placeholder_color_, &placeholder_pos_})
      if (img->image)
        vk::image_barrier(cmd, img->image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                          VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT,
                          VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    initialised_ = true;
  }
  if (lut_dirty_) {
    vk::image_barrier(cmd, lut_.image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                      VK_ACCESS_SHADER_READ_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                      VK_PIPELINE_STAGE_TRANSFER_BIT);
    VkBufferImageCopy c{};
    c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    c.imageExtent = {uint32_t(kLutTexels), 1, 1};
    vkCmdCopyBufferToImage(cmd, lut_staging_.buffer, lut_.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &c);
    vk::image_barrier(cmd, lut_.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                      VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                      VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    lut_dirty_ = false;
  }
  // Only the pixels whose rays can meet the content box are marched (over meshes: every pixel,
  // each shows its surface); the rest are cleared to what a ray that meets nothing writes.
  PixelRect rect{0, 0, width_, height_};
  if (mesh_layer < 0) {
    const glm::dvec3 lo = glm::max(glm::max(u.clip_lo, glm::dvec3(0)), u.content_lo);
    const glm::dvec3 hi = glm::min(glm::min(u.clip_hi, glm::dvec3(u.dims[0], u.dims[1], u.dims[2])), u.content_hi);
    rect = box_pixel_rect(r, lo, hi, width_, height_);
  }
  if (rect.x0 > 0xffff || rect.y0 > 0xffff) rect = PixelRect{0, 0, width_, height_};  // origin: 16 bits each
  const bool whole = rect.x0 == 0 && rect.y0 == 0 && rect.x1 == width_ && rect.y1 == height_;
  if (!whole && !one_group) clear_output(cmd, mode);
  const uint32_t gx = (rect.x1 - rect.x0 + SOKUDO_LOCAL_X - 1) / SOKUDO_LOCAL_X;
  const uint32_t gy = (rect.y1 - rect.y0 + SOKUDO_LOCAL_Y - 1) / SOKUDO_LOCAL_Y;
  // lavapipe hands each thread a contiguous run of workgroups: rows go in a stride order (shader).
  uint32_t stride = std::max(1u, uint32_t(0.618 * gy));
  while (std::gcd(stride, std::max(gy, 1u)) != 1) ++stride;
  FrameParamsStd140 p{};
  put(p.eye, r.eye, r.ortho ? 1 : 0);
  put(p.corner, r.corner, 0);
  const uint32_t origin = rect.x0 | rect.y0 << 16;  // read as bits through the storage view (R.corner.w)
  std::memcpy(&p.corner[3], &origin, 4);
  put(p.du, r.du, r.footprint);
  put(p.dv, r.dv, u.lod_bias);
  put(p.forward, r.forward, u.step);
  put(p.dims, glm::dvec3(u.dims[0], u.dims[1], u.dims[2]), u.levels);
  put(p.clip_lo, u.clip_lo, u.jitter ? 1 : 0);
  put(p.clip_hi, glm::min(u.clip_hi, glm::dvec3(1e30)), u.iso_window);
  put(p.content_lo, u.content_lo, 0);
  put(p.content_hi, glm::min(u.content_hi, glm::dvec3(1e30)), 0);
  put(p.world, u.world_rel, u.anisotropic ? 1 : 0);
  put(p.light, u.key_light, 0);
  float inv[3];
  residency_.atlas_geometry(p.atlas_slots, inv);
  put(p.atlas_inv, glm::dvec3(inv[0], inv[1], inv[2]), 0);
  std::memcpy(&p.atlas_inv[3], &stride, 4);
  p.atlas_slots[2] = u.frame;
  p.atlas_slots[3] = width_;
  p.value_map[0] = float(u.window_scale), p.value_map[1] = float(u.window_offset), p.value_map[2] = float(u.step);
  p.value_map[3] = float(mesh_layer < 0 ? 0 : mesh_layer);
  p.cells[0] = float(u.clear_below), p.cells[1] = float(u.clear_above), p.cells[2] = u.cells ? 1.0f : 0.0f;
  p.cells[3] = u.cell_cache ? 1.0f : 0.0f;
  for (size_t l = 0; l < SOKUDO_MAX_LEVELS; ++l) {  // unbounded where not given
    const bool given = l < u.level_content_lo.size();
    put(p.level_content_lo[l], given ? glm::max(u.level_content_lo[l], glm::dvec3(-1e30)) : glm::dvec3(-1e30), 0);
    put(p.level_content_hi[l], given ? glm::min(u.level_content_hi[l], glm::dvec3(1e30)) : glm::dvec3(1e30), 0);
  }
  for (size_t l = 0; l < u.level_grid.size() && l < SOKUDO_MAX_LEVELS; ++l) {
    std::memcpy(p.level_grid[l], u.level_grid[l].data(), 16);
    std::memcpy(p.level_scale[l], u.level_scale[l].data(), 16);
  }
  std::memcpy(uniforms_.mapped, &p, sizeof(p));
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE,
                    pipeline(mode, mesh_layer >= 0 && has_mesh_, u.shade, u.anisotropic));
  vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, desc_.layout, 0, 1, &desc_.set, 0, nullptr);
  if (one_group)
    vkCmdDispatch(cmd, 1, 1, 1);
  else if (gx && gy)
    vkCmdDispatch(cmd, gx, gy, 1);
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

}  // namespace sokudo
