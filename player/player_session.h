// PlayerSession: one open archive streamed and rendered, frame by frame. The data paths:
//   volume: archive (mapped) -> BrickStreamer (workers) -> BrickCache + Residency (atlas | sparse)
//           -> page table -> VolumeRenderer (ray march)
//   mesh:   archive (mapped) -> MeshPageStreamer (workers) -> page cache (BrickCache) + page pool
//           -> MeshRenderer (meshlet cull + draw) -> colour / position targets
//   both -> presenter (headless PNG | window). In a mixed scene the meshes are drawn first and the
//   rays stop at their surfaces. With --stereo both eyes are drawn (multiview) and written side by side.
// frame() never waits on I/O: it takes whatever bricks and pages the workers finished, uploads
// them, renders with coarser levels where finer bricks are missing (and without missing mesh
// pages), and reports whether the frame was complete (no ray reached a missing brick, no visible
// brick or mesh page was missing).
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_set>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "player/brick_cache.h"
#include "player/brick_streamer.h"
#include "player/brick_visibility.h"
#include "player/camera.h"
#include "player/mesh_renderer.h"
#include "player/mesh_streamer.h"
#include "player/mesh_visibility.h"
#include "player/residency.h"
#include "player/transfer_function.h"
#include "player/vk_device.h"
#include "player/vk_resources.h"
#include "player/volume_renderer.h"

namespace sokudo {

struct PlayerSettings {
  std::string archive, object, renderer;
  std::string mesh_object;  // --mesh: the mesh object (default: the only one)
  std::string only;         // "", "volume" or "mesh": draw one kind of a mixed archive
  uint32_t width = 256, height = 256;
  int mode = 0;  // SOKUDO_MODE_*
  std::string view = "iso";
  bool ortho = false;
  double zoom = 1, orbit_deg = 0;
  uint32_t time = 0;
  double step = 1;
  double lod_bias = 0;      // levels coarser than the pixels need (the budget may add more)
  bool jitter = true, skip = true;
  bool cull = true;         // meshlet culling (--no-cull draws every resident meshlet)
  bool stereo = false;      // two eyes, side by side
  double ipd = -1;          // eye separation in model units (< 0: 1/20 of the scene radius)
  double eye_offset = 0;    // mono: moves the eye along the camera's right axis (model units)
  std::optional<std::pair<double, double>> window;
  std::optional<double> iso;
  std::string tf = "grey", lut_file;
  std::optional<std::array<double, 6>> clip;  // x0,y0,z0,x1,y1,z1 in level-0 voxels
  uint64_t budget = 256ull << 20;
  int threads = 0;
  uint32_t evict_after = 60;
  bool validation = false;
  // Window only (scripted runs and tests): quit after this many frames (0: never), and run this
  // shell command (e.g. a screenshot of the X screen) once before the last frame.
  uint32_t quit_after = 0;
  std::string screenshot_cmd;
};

struct PlayerStats {
  std::vector<double> frame_ms;
  double first_complete_ms = -1;
  double first_request_ms = -1;  // the first brick requested from the streamer (volumes)
  uint64_t bricks_visible = 0, bricks_uploaded = 0;
  uint64_t bricks_reuploaded = 0;  // uploads of a brick that had been resident before and was evicted
  uint64_t meshlets_drawn = 0, triangles_drawn = 0, pages_visible = 0, pages_uploaded = 0, pages_reuploaded = 0;
};

class PlayerSession {
 public:
  using Clock = std::chrono::steady_clock;
  // device_options: what the presenter needs (instance extensions, swapchain).
  static Result<std::unique_ptr<PlayerSession>> create(const PlayerSettings& s, vk::DeviceOptions device_options,
                                                       Clock::time_point start);
  ~PlayerSession();

  struct FrameResult {
    bool complete = false;
    uint32_t missing = 0;
    // Incomplete because the view needs more than the budget holds: more mesh pages than the pool
    // has slots, or more bricks of the coarsest level than the residency has slots.
    bool budget_full = false;
    double ms = 0;
  };
  // extra: commands appended after the ray march (window blit); wait/signal: swapchain semaphores.
  FrameResult frame(bool readback, const std::function<void(VkCommandBuffer)>& extra = {},
                    VkSemaphore wait = VK_NULL_HANDLE, VkSemaphore signal = VK_NULL_HANDLE);
  // Waits up to ms for a finished brick or page (headless idle only).
  void wait_for_bricks(int ms);

  // Interactive changes (take effect next frame).
  Camera& camera() { return camera_; }
  void set_mode(int mode);
  int mode() const { return mode_; }
  void set_window(double lo, double hi);
  std::pair<double, double> window() const { return {lo_, hi_}; }
  Status set_transfer(const std::string& preset);
  void set_time(uint32_t t);
  uint32_t time() const { return time_; }
  uint32_t timesteps() const { return view_ ? view_->timesteps() : 1; }
  void set_skip(bool on);

  const vk::Device& device() const { return device_; }
  bool has_volume() const { return view_.has_value(); }
  bool has_mesh() const { return mesh_.has_value(); }
  // The picture: width() x height() RGBA8 (both eyes side by side with --stereo).
  uint32_t width() const { return settings_.width * views_; }
  uint32_t height() const { return settings_.height; }
  const uint8_t* readback() const { return static_cast<const uint8_t*>(readback_.mapped); }
  // The image the window blits from (mono only), left in GENERAL after frame().
  VkImage output_image() const;
  const char* renderer_name() const { return renderer_name_.c_str(); }
  const char* residency_name() const { return residency_ ? residency_->name() : "page-pool"; }
  uint32_t resident() const { return (cache_ ? cache_->resident() : 0) + (page_cache_ ? page_cache_->resident() : 0); }
  size_t streaming() const { return (streamer_ ? streamer_->busy() : 0) + (page_streamer_ ? page_streamer_->busy() : 0); }
  uint64_t bytes_streamed() const {
    return (streamer_ ? streamer_->bytes_streamed() : 0) + (page_streamer_ ? page_streamer_->bytes_streamed() : 0);
  }
  uint64_t gpu_bytes_peak() const { return tracker_.peak; }
  uint64_t gpu_bytes() const { return tracker_.current; }
  uint64_t budget() const { return settings_.budget; }
  double lod_bias() const { return lod_bias_; }
  const PlayerStats& stats() const { return stats_; }
  std::string stats_json() const;

 private:
  PlayerSession() = default;
  const BrickTable& table(uint32_t t);
  void refresh_skip();
  void write_page_table();
  // Eye cameras of this frame (one, or two for --stereo).
  std::vector<Camera> eye_cameras() const;
  // Volume: visibility, eviction, uploads into the staging buffer; returns the visible entries.
  // Bricks the residency could not make resident (out of memory): out of the cache, marked failed.
  void drop_unplaced(const std::vector<BrickKey>& keys);
  std::vector<uint32_t> stream_bricks(const std::vector<RaySetup>& rays, ViewQuery& q);
  // Mesh: page visibility, eviction, uploads into the pool; returns the visible pages.
  std::vector<uint32_t> stream_pages(const std::vector<MeshViewSetup>& views);
  void record_copy_to_readback(VkCommandBuffer cmd, VkImage image, uint32_t layer, uint32_t eye);

  PlayerSettings settings_;
  Clock::time_point start_;
  std::unique_ptr<Archive> archive_;
  std::optional<VolumeView> view_;
  std::optional<MeshView> mesh_;
  SceneMap map_;
  glm::dvec3 scene_center_{0};
  double scene_radius_ = 1;
  uint32_t views_ = 1;
  std::string mesh_renderer_name_;
  std::unique_ptr<MeshRenderer> mesh_renderer_;
  std::unique_ptr<BrickCache> page_cache_;  // slots of the page pool: key {0, 0, page}
  std::unique_ptr<MeshPageStreamer> page_streamer_;
  std::vector<uint8_t> page_failed_;
  std::unordered_set<uint32_t> logged_page_failures_;
  vk::Buffer readback_;
  vk::Device device_;
  vk::MemoryTracker tracker_;
  std::unique_ptr<Residency> residency_;
  std::string renderer_name_;
  std::string renderer_fallback_;  // why the registry's choice could not be used ("" when it was)
  std::unique_ptr<VolumeRenderer> renderer_;
  std::unique_ptr<BrickCache> cache_;
  std::unique_ptr<BrickStreamer> streamer_;
  vk::Buffer staging_;
  uint32_t staging_slots_ = 0;
  vk::Commands commands_;
  ValueRange range_;
  std::map<uint32_t, std::unique_ptr<BrickTable>> tables_;
  std::vector<uint8_t> skip_;
  std::vector<int32_t> slot_of_;  // current time step: entry -> slot, -1 when not resident
  // Per page entry of the current time step: 0, or why it is never streamed again this session.
  enum : uint8_t { kUnreadable = 1 /* shown empty */, kNoMemory = 2 /* drawn from coarser levels */ };
  std::vector<uint8_t> failed_;
  std::unordered_set<BrickKey, BrickKeyHash> ever_uploaded_;  // for bricks_reuploaded
  std::unordered_set<uint32_t> ever_uploaded_pages_;           // for pages_reuploaded
  bool slots_exhausted_ = false;  // this frame a brick found no slot, at the coarsest level
  std::unordered_set<uint64_t> logged_failures_;  // (time << 32) | entry of bricks already reported
  std::vector<uint32_t> requested_;  // from the last frame's feedback
  Camera camera_;
  TransferFunction tf_;
  int mode_ = 0;
  double lo_ = 0, hi_ = 1;
  uint32_t time_ = 0;
  bool skip_dirty_ = true;
  double lod_bias_ = 0;
  uint64_t frame_ = 0;
  PlayerStats stats_;
};

}  // namespace sokudo
