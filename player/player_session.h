// PlayerSession: one open archive streamed and rendered, frame by frame. The data path:
// archive (mapped) -> BrickStreamer (workers) -> BrickCache + Residency (atlas | sparse) ->
// page table -> VolumeRenderer (ray march) -> presenter (headless PNG | window).
// frame() never waits on I/O: it takes whatever bricks the workers finished, uploads them,
// renders with coarser levels where finer ones are missing, and reports whether the frame was
// complete (no ray reached a missing brick and no visible brick was missing).
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_set>
#include <vector>

#include "formats/archive_reader.h"
#include "player/brick_cache.h"
#include "player/brick_streamer.h"
#include "player/brick_visibility.h"
#include "player/camera.h"
#include "player/residency.h"
#include "player/transfer_function.h"
#include "player/vk_device.h"
#include "player/vk_resources.h"
#include "player/volume_renderer.h"

namespace sokudo {

struct PlayerSettings {
  std::string archive, object, renderer;
  uint32_t width = 256, height = 256;
  int mode = 0;  // SOKUDO_MODE_*
  std::string view = "iso";
  bool ortho = false;
  double zoom = 1, orbit_deg = 0;
  uint32_t time = 0;
  double step = 1;
  bool jitter = true, skip = true;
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
  uint64_t bricks_visible = 0, bricks_uploaded = 0;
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
    double ms = 0;
  };
  // extra: commands appended after the ray march (window blit); wait/signal: swapchain semaphores.
  FrameResult frame(bool readback, const std::function<void(VkCommandBuffer)>& extra = {},
                    VkSemaphore wait = VK_NULL_HANDLE, VkSemaphore signal = VK_NULL_HANDLE);
  void wait_for_bricks(int ms) { streamer_->wait_ready(ms); }

  // Interactive changes (take effect next frame).
  Camera& camera() { return camera_; }
  void set_mode(int mode);
  int mode() const { return mode_; }
  void set_window(double lo, double hi);
  std::pair<double, double> window() const { return {lo_, hi_}; }
  Status set_transfer(const std::string& preset);
  void set_time(uint32_t t);
  uint32_t time() const { return time_; }
  uint32_t timesteps() const { return view_->timesteps(); }
  void set_skip(bool on);

  const vk::Device& device() const { return device_; }
  VolumeRenderer& renderer() { return *renderer_; }
  const VolumeView& volume() const { return *view_; }
  const char* renderer_name() const { return renderer_name_.c_str(); }
  const char* residency_name() const { return residency_->name(); }
  uint32_t resident() const { return cache_->resident(); }
  size_t streaming() const { return streamer_->busy(); }
  uint64_t bytes_streamed() const { return streamer_->bytes_streamed(); }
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

  PlayerSettings settings_;
  Clock::time_point start_;
  std::unique_ptr<Archive> archive_;
  std::optional<VolumeView> view_;
  vk::Device device_;
  vk::MemoryTracker tracker_;
  std::unique_ptr<Residency> residency_;
  std::string renderer_name_;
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
  std::vector<uint8_t> failed_;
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
