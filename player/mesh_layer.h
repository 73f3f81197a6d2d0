// MeshLayer: one mesh object streamed and drawn.
//   archive (mapped) -> MeshPageStreamer (workers) -> page cache (BrickCache) + page pool
//   -> MeshRenderer (meshlet cull + draw, every eye at once) -> colour / position targets
// Missing pages are simply not drawn this frame. Built by the registry's "meshlet-mesh-shader"
// and "meshlet-compute" entries.
#pragma once

#include <memory>
#include <unordered_set>
#include <vector>

#include "formats/archive/mesh_view.h"
#include "player/brick_cache.h"
#include "player/layer.h"
#include "player/mesh_renderer.h"
#include "player/mesh_streamer.h"

namespace sokudo {

class MeshLayer final : public Layer {
 public:
  MeshLayer(const LayerSetup& setup, bool mesh_shader, const char* renderer);
  ~MeshLayer() override;

  void stream(const FrameView& f) override;
  void record(VkCommandBuffer cmd, const FrameView& f) override;
  void record_eye(VkCommandBuffer, const FrameView&, uint32_t) override {}
  uint64_t uploaded() const override { return pages_uploaded_; }  // pages go into the pool in stream()
  bool wants() const override { return wants_; }
  LayerFrame finish(const FrameView& f) override;
  LayerPicture picture() const override;
  void stats(nlohmann::json& j) const override;
  const char* renderer() const override { return renderer_; }
  const char* residency() const override { return "page-pool"; }
  uint32_t resident() const override { return cache_->resident(); }
  size_t streaming() const override { return streamer_->busy(); }
  uint64_t bytes_streamed() const override { return streamer_->bytes_streamed(); }
  void wait_ready(int ms) override;

 private:
  const vk::Device& device_;
  const PlayerSettings& settings_;
  const MeshView& mesh_;
  const SceneSpace& scene_;
  const char* renderer_;
  std::unique_ptr<MeshRenderer> renderer_impl_;
  std::unique_ptr<BrickCache> cache_;  // slots of the page pool: key {0, 0, page}
  std::unique_ptr<MeshPageStreamer> streamer_;
  std::vector<uint8_t> failed_;
  std::unordered_set<uint32_t> logged_failures_;
  std::unordered_set<uint32_t> ever_uploaded_;  // for pages_reuploaded
  std::vector<MeshViewSetup> views_;            // this frame's, one per eye
  std::vector<uint32_t> needed_;                // this frame's visible pages
  bool wants_ = false;                          // the last stream() requested pages
  uint64_t meshlets_drawn_ = 0, triangles_drawn_ = 0, pages_visible_ = 0, pages_uploaded_ = 0, pages_reuploaded_ = 0;
};

// The registry's factories and budget demand (the same for both mesh renderers).
Result<std::unique_ptr<Layer>> make_mesh_shader_layer(const LayerSetup& setup, std::string* cannot_hold);
Result<std::unique_ptr<Layer>> make_compute_mesh_layer(const LayerSetup& setup, std::string* cannot_hold);
LayerDemand mesh_layer_demand(const LayerSource& src, const PlayerSettings& s, uint32_t views, bool covered);
// The --stats keys of a mesh layer, for a scene without one (every key is in every run).
void mesh_layer_stats_absent(nlohmann::json& j);

}  // namespace sokudo
