// PlayerSession: one open archive drawn frame by frame, as a loop over layers (player/layer.h) in
// draw order: a mesh layer, then a volume layer whose rays stop at the mesh surfaces (either may
// be absent). The registry (player/renderer_registry.h) decides which layers are built and how;
// the session only opens the objects, sets up the scene space, the camera and the budget split,
// and runs the frame: every layer streams, records its commands once and then per eye, and the
// last layer's picture is read back or shown. With --stereo both eyes are drawn (multiview where
// a layer draws every eye at once) and written side by side.
// frame() never waits on I/O: each layer takes whatever its workers finished, renders with what
// is resident (coarser levels for missing bricks, no missing mesh pages), and reports whether the
// frame was complete (no ray reached a missing brick, no visible brick or mesh page was missing).
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "player/camera.h"
#include "player/layer.h"
#include "player/play_settings.h"
#include "player/transfer_function.h"
#include "player/vk_device.h"
#include "player/vk_resources.h"

namespace sokudo {

class VolumeLayer;
struct LayerKind;

// The exit code (formats/archive/exit_codes.h) for a session that could not be created: the
// device lacks a feature (kUnsupported), else the archive or the options could not be used.
int play_exit_code(const Status& s);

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
  // extra: commands appended after the layers (window blit); wait/signal: swapchain semaphores.
  FrameResult frame(bool readback, const std::function<void(VkCommandBuffer)>& extra = {},
                    VkSemaphore wait = VK_NULL_HANDLE, VkSemaphore signal = VK_NULL_HANDLE);
  // Waits up to ms for a finished brick or page (headless idle only).
  void wait_for_bricks(int ms);
  // Streams and uploads what the next frame's view needs, without drawing, until nothing it asked
  // for is in flight, nothing more can be placed (the budget is full), or max_ms passed: the next
  // frame() then draws the view in one render instead of a frame per staging batch. Headless only
  // (the window shows the coarse picture at once and refines it frame by frame).
  void prefetch(int max_ms);

  // Interactive changes (take effect next frame); they address the volume layer, when there is one.
  Camera& camera() { return camera_; }
  void set_mode(int mode);
  int mode() const;
  void set_window(double lo, double hi);
  std::pair<double, double> window() const;
  Status set_transfer(const std::string& preset);
  void set_time(uint32_t t);
  uint32_t time() const;
  uint32_t timesteps() const;
  void set_skip(bool on);

  const vk::Device& device() const { return device_; }
  // The picture: width() x height() RGBA8 (both eyes side by side with --stereo).
  uint32_t width() const { return settings_.width * scene_.views; }
  uint32_t height() const { return settings_.height; }
  const uint8_t* readback() const { return static_cast<const uint8_t*>(readback_.mapped); }
  // The image the window blits from (mono only), left in GENERAL after frame().
  VkImage output_image() const { return layers_.back()->picture().image; }
  // The top layer's renderer and residency (the volume's in a mixed scene).
  const char* renderer_name() const { return layers_.back()->renderer(); }
  const char* residency_name() const { return layers_.back()->residency(); }
  uint32_t resident() const;
  size_t streaming() const;
  uint64_t bytes_streamed() const;
  uint64_t gpu_bytes_peak() const { return tracker_.peak; }
  uint64_t gpu_bytes() const { return tracker_.current; }
  uint64_t budget() const { return settings_.budget; }
  std::string stats_json() const;

 private:
  PlayerSession() = default;
  Status open_sources();
  void setup_scene();
  Status build_layers(int threads);
  // Eye cameras of this frame (one, or two for --stereo).
  std::vector<Camera> eye_cameras() const;
  FrameView frame_view(uint64_t frame) const;
  uint64_t uploaded() const;
  template <class T>
  T sum(T (Layer::*count)() const) const;
  void record_copy_to_readback(VkCommandBuffer cmd, const LayerPicture& p, uint32_t eye);

  PlayerSettings settings_;
  Clock::time_point start_;
  std::unique_ptr<Archive> archive_;
  std::vector<std::unique_ptr<LayerSource>> sources_;  // one per layer, in draw order
  std::vector<const LayerKind*> kinds_;                // of each source
  SceneSpace scene_;
  Camera camera_;
  TransferFunction tf_;
  vk::Device device_;
  vk::MemoryTracker tracker_;
  vk::Buffer readback_;
  vk::Commands commands_;
  std::vector<std::unique_ptr<Layer>> layers_;  // draw order
  VolumeLayer* volume_ = nullptr;               // the layer the interactive controls address
  std::string renderer_fallback_;               // why a registry choice could not be used ("" when every one was)
  uint64_t frame_ = 0;
  std::vector<double> frame_ms_;
  double first_complete_ms_ = -1;
  bool warmed_up_ = false;  // the first prefetch recorded each layer's warm-up draw
};

}  // namespace sokudo
