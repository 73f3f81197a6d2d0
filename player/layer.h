// A layer: one archive object drawn into the picture (a volume, a mesh), owning its streaming,
// residency, command recording and statistics. PlayerSession is a frame loop over its layers, in
// draw order; each layer may draw over the picture of the layer before it (a volume's rays stop at
// the mesh surfaces drawn first). The registry (player/renderer_registry.h) builds them: each
// entry carries a budget demand and a factory, so adding a kind of layer touches neither the loop
// nor the budget split (docs/architecture.md "Adding a layer").
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <vulkan/vulkan.h>

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "formats/archive/volume_view.h"
#include "player/brick_visibility.h"
#include "player/budget_plan.h"
#include "player/mesh_visibility.h"
#include "player/play_settings.h"
#include "player/transfer_function.h"
#include "player/vk_device.h"
#include "player/vk_resources.h"

namespace sokudo {

// Milliseconds since t (the session's and the layers' timings share one clock).
inline double ms_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// The object a layer draws, opened from the archive (the views stay valid while the session lives).
struct LayerSource {
  const Archive* archive = nullptr;
  size_t object = 0;
  std::optional<VolumeView> volume;  // set for volume layers
  std::optional<MeshView> mesh;      // set for mesh layers
};

// The scene every layer draws into: level-0 voxels of the volume (or the mesh's box at the origin).
struct SceneSpace {
  SceneMap map;  // model (physical) coordinates -> scene
  glm::dvec3 center{0};
  double radius = 1;
  uint32_t views = 1;  // eyes (2 with --stereo)
};

// One frame as every layer sees it.
struct FrameView {
  uint64_t frame = 0;              // the frame counter (LRU clock of the caches)
  uint32_t width = 0, height = 0;  // per eye
  std::vector<RaySetup> rays;      // per eye, in scene (voxel) space
};

// What a layer leaves for the next one and for the readback.
struct LayerPicture {
  VkImage image = VK_NULL_HANDLE;  // RGBA8, GENERAL after the layer's commands
  uint32_t layer_of_eye0 = 0;      // array layer of eye 0; eye e is at layer_of_eye0 + e * layer_step
  uint32_t layer_step = 0;
  VkImageView color = VK_NULL_HANDLE, position = VK_NULL_HANDLE;  // 2D array views, a layer per eye
};

// How a layer's frame ended.
struct LayerFrame {
  uint32_t missing = 0;      // lookups or visible items that were not resident
  bool all_visible = true;   // every visible brick / page was resident (or known unreadable)
  bool budget_full = false;  // the view needs more than the budget holds
};

// What a factory gets to build a layer.
struct LayerSetup {
  const vk::Device* device = nullptr;
  vk::MemoryTracker* tracker = nullptr;
  const PlayerSettings* settings = nullptr;
  const SceneSpace* scene = nullptr;
  const LayerSource* source = nullptr;
  const TransferFunction* tf = nullptr;
  std::chrono::steady_clock::time_point start;
  int threads = 1;
  uint64_t store_bytes = 0;             // its share of the budget (LayerDemand::min_store at least)
  const LayerPicture* below = nullptr;  // the picture drawn before this layer (nullptr: none)
  bool covered = false;                 // a layer is drawn over this one (it needs the scene positions)
};

class Layer {
 public:
  virtual ~Layer() = default;
  // CPU side of a frame: visibility, eviction, the items the workers finished taken into
  // staging. Never waits on I/O.
  virtual void stream(const FrameView& f) = 0;
  // Commands once per frame before any eye: uploads, passes that draw every eye at once.
  virtual void record(VkCommandBuffer cmd, const FrameView& f) = 0;
  // Only the uploads of what stream() took (PlayerSession::prefetch: streaming without drawing).
  virtual void record_uploads(VkCommandBuffer) {}
  // Once, during the first prefetch: a minimal draw with the pipeline the first frame uses, so that
  // a driver that compiles on first use (lavapipe) does it while the workers stream.
  virtual void record_warm_up(VkCommandBuffer, const FrameView&) {}
  // Items made resident, or found not to be needed once read, so far (progress of a prefetch).
  virtual uint64_t uploaded() const = 0;
  // Whether the last stream() found items the view needs that are not resident yet (requests for
  // later time steps do not count).
  virtual bool wants() const = 0;
  // Commands of one eye (eyes after the first follow a submit: see PlayerSession::frame).
  virtual void record_eye(VkCommandBuffer cmd, const FrameView& f, uint32_t eye) = 0;
  // After the frame's commands completed: feedback read back, what was missing counted.
  virtual LayerFrame finish(const FrameView& f) = 0;
  // The picture after this layer drew (the next layer composes over it; the last is shown).
  virtual LayerPicture picture() const = 0;
  // Its keys of --stats (player/README.md lists them).
  virtual void stats(nlohmann::json& j) const = 0;

  virtual const char* renderer() const = 0;
  virtual const char* residency() const = 0;
  virtual uint32_t resident() const = 0;
  virtual size_t streaming() const = 0;  // requests in flight
  virtual uint64_t bytes_streamed() const = 0;
  virtual void wait_ready(int ms) = 0;  // until a requested item is finished (or ms)
};

}  // namespace sokudo
