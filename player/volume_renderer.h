// VolumeRenderer: the ray-march dispatch. Owns the three mode pipelines (dvr / mip / iso, one
// specialised pipeline each), the frame uniforms, the page table and feedback buffers, the
// transfer-function LUT and the output image; the volume texture(s) come from the Residency.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <vector>

#include "player/camera.h"
#include "player/residency.h"
#include "player/transfer_function.h"
#include "player/vk_resources.h"
#include "shaders/config.h"

namespace sokudo {

struct FrameUniforms {
  glm::dvec3 clip_lo{0}, clip_hi{1e30};
  double dims[3] = {1, 1, 1};
  uint32_t levels = 1;
  double step = 1;
  bool jitter = true;
  double iso_window = 0.5;                         // iso value in window units
  double window_scale = 1, window_offset = 0;      // window units = unorm * scale + offset
  bool cells = true;                               // rays leap over cells that cannot contribute
  bool cell_cache = true;                          // a ray looks up the page table once per cell
  double clear_below = -1e30, clear_above = 1e30;  // dvr: transparent at or below / above (window units)
  // The box (level-0 voxels) of every brick not skipped: a ray outside it meets nothing.
  glm::dvec3 content_lo{-1e30}, content_hi{1e30};
  // The same per level (rays sampling level L meet nothing outside its box); a level not given is
  // unbounded (the box above still holds).
  std::vector<glm::dvec3> level_content_lo, level_content_hi;
  double lod_bias = 0;
  // World geometry: spacing / smallest spacing per axis (anisotropic when not all 1); the unit
  // direction towards the key light in world space; shade: light dvr samples (iso is always lit
  // unless shade is off).
  glm::dvec3 world_rel{1};
  bool anisotropic = false;
  glm::dvec3 key_light{0, 0, -1};
  bool shade = false;
  uint32_t frame = 0;
  std::vector<std::array<uint32_t, 4>> level_grid;  // grid xyz, first entry
  std::vector<std::array<float, 4>> level_scale;    // level dims xyz, 2^-L
};

class VolumeRenderer {
 public:
  // mesh_color / mesh_pos: the draw pass's targets in a mixed scene (2D array views, a layer per
  // eye); null for a volume alone (1x1 placeholders are bound and the MESH pipelines unused).
  VolumeRenderer(const vk::Device& d, vk::MemoryTracker& t, Residency& residency, bool sparse_shader,
                 uint32_t page_entries, uint32_t width, uint32_t height, VkImageView mesh_color = VK_NULL_HANDLE,
                 VkImageView mesh_pos = VK_NULL_HANDLE);
  ~VolumeRenderer();

  static uint64_t fixed_bytes(uint64_t page_entries, uint32_t width, uint32_t height);
  // Device memory of the cell ranges of `slots` resident bricks (brick_cells.h).
  static uint64_t cell_bytes(uint32_t slots);

  // step: --step, the voxels a level-0 sample stands for (the LUT rows' opacity correction).
  void set_transfer_function(const TransferFunction& tf, double step);
  uint32_t* page_table() { return static_cast<uint32_t*>(pages_.mapped); }
  // Per page entry: the dilated max as 16-bit unorm of the value range (MIP skips bricks that
  // cannot raise a ray's maximum); 0xffff disables it.
  uint32_t* brick_max() { return static_cast<uint32_t*>(maxes_.mapped); }
  // The cell ranges of the brick now in `slot` (SOKUDO_CELL_RECORD, brick_cell_ranges).
  void set_cells(uint32_t slot, const std::vector<uint32_t>& ranges);
  // A slot's record in place (the layer sets its runs: cell_runs).
  uint32_t* cell_record(uint32_t slot) {
    return static_cast<uint32_t*>(cells_.mapped) + uint64_t(slot) * SOKUDO_CELL_RECORD;
  }
  uint32_t cell_slots() const { return cell_slots_; }
  // [0] reserved, then one flag per entry: a ray wanted it and found it missing.
  uint32_t* feedback() { return static_cast<uint32_t*>(feedback_.mapped); }
  void clear_feedback();
  // Records LUT upload (when changed), then the dispatch writing the output image (left in GENERAL).
  // mesh_layer >= 0: rays stop at the surfaces of that layer of the mesh targets.
  // one_group: a single workgroup (the warm-up that makes the driver compile the pipeline while
  // bricks stream; the next frame clears the feedback it wrote and redraws every pixel).
  void record(VkCommandBuffer cmd, int mode, const RaySetup& rays, const FrameUniforms& u, int mesh_layer = -1,
              bool one_group = false);
  VkImage output_image() const { return output_.image; }
  uint32_t width() const { return width_; }
  uint32_t height() const { return height_; }

 private:
  void clear_output(VkCommandBuffer cmd, int mode);
  const vk::Device& device_;
  uint32_t cell_slots_ = 0;
  vk::MemoryTracker& tracker_;
  Residency& residency_;
  uint32_t width_, height_, entries_;
  vk::DescriptorSet desc_;  // set layout, pipeline layout, pool and the one set
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkPipeline pipeline(int mode, bool mesh, bool shade, bool anisotropic);
  VkPipeline pipelines_[3][2][2][2] = {};  // [mode][mesh][shade][anisotropic dvr], created on first use
  bool has_mesh_ = false;                  // mixed scene: the MESH pipelines can be used
  VkSampler volume_sampler_ = VK_NULL_HANDLE, lut_sampler_ = VK_NULL_HANDLE;
  vk::Buffer uniforms_, pages_, maxes_, cells_, feedback_, lut_staging_;
  vk::Image lut_, output_, placeholder_color_, placeholder_pos_;
  bool lut_dirty_ = true, initialised_ = false;
  uint32_t volume_descriptors_ = 1;
};

}  // namespace sokudo
