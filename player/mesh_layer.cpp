#include "player/mesh_layer.h"
#include "formats/archive/mesh_view.h"

#include <nlohmann/json.hpp>

#include <cstdio>

namespace sokudo {

LayerDemand mesh_layer_demand(const LayerSource& src, const PlayerSettings& s, uint32_t views, bool covered) {
  const MeshView& m = *src.mesh;
  return mesh_demand(MeshRenderer::slot_bytes(m), MeshRenderer::fixed_bytes(m, s.width, s.height, views, covered),
                     m.pages().size());
}

Result<std::unique_ptr<Layer>> make_mesh_shader_layer(const LayerSetup& su, std::string*) {
  return std::unique_ptr<Layer>(new MeshLayer(su, true, "meshlet-mesh-shader"));
}

Result<std::unique_ptr<Layer>> make_compute_mesh_layer(const LayerSetup& su, std::string*) {
  return std::unique_ptr<Layer>(new MeshLayer(su, false, "meshlet-compute"));
}

MeshLayer::MeshLayer(const LayerSetup& su, bool mesh_shader, const char* renderer)
    : device_(*su.device), settings_(*su.settings), mesh_(*su.source->mesh), scene_(*su.scene), renderer_(renderer) {
  MeshRenderer::Config c;
  c.width = settings_.width, c.height = settings_.height, c.views = scene_.views, c.cull = settings_.cull;
  c.pool_bytes = su.store_bytes;
  c.position_target = su.covered;
  c.mesh_shader = mesh_shader;
  renderer_impl_ = std::make_unique<MeshRenderer>(device_, *su.tracker, mesh_, scene_.map, c);
  cache_ = std::make_unique<BrickCache>(renderer_impl_->capacity());
  streamer_ = std::make_unique<MeshPageStreamer>(mesh_, su.threads);
  failed_.assign(mesh_.pages().size(), 0);
}

MeshLayer::~MeshLayer() {
  streamer_.reset();
  vkDeviceWaitIdle(device_.device);
  renderer_impl_.reset();
}

void MeshLayer::stream(const FrameView& f) {
  views_.clear();
  for (const auto& r : f.rays) views_.push_back(mesh_view(r, f.width, f.height, scene_.center, scene_.radius));
  needed_ = select_pages(mesh_.pages(), scene_.map, views_);
  pages_visible_ = needed_.size();
  std::vector<uint32_t> wanted;
  for (uint32_t pg : needed_) {
    if (failed_[pg]) continue;
    if (auto slot = cache_->find(BrickKey{0, 0, pg}))
      cache_->touch(*slot, f.frame);
    else
      wanted.push_back(pg);
  }
  for (auto& [slot, k] : cache_->evict_unseen(f.frame, settings_.evict_after)) renderer_impl_->evict(uint32_t(k.index));
  // Take what the workers finished: a slot each (the least recently seen page not needed by
  // this frame gives its slot up), copied into the pool.
  for (auto& pg : streamer_->take(64)) {
    if (pg.failed) {
      failed_[pg.page] = 1;
      if (logged_failures_.insert(pg.page).second)
        std::fprintf(stderr, "sokudo-play: mesh page #%u unreadable, not drawn: %s\n", pg.page, pg.error.c_str());
      continue;
    }
    const BrickKey key{0, 0, pg.page};
    if (cache_->find(key)) continue;
    auto a = cache_->allocate(key, f.frame, f.frame);
    if (!a) continue;  // every slot holds a page this frame draws: over budget, keep what is there
    if (a->evicted) renderer_impl_->evict(uint32_t(a->evicted->index));
    renderer_impl_->place(pg.page, a->slot, pg.bytes);
    ++pages_uploaded_;
    if (!ever_uploaded_.insert(pg.page).second) ++pages_reuploaded_;
  }
  wants_ = !wanted.empty();
  streamer_->want(wanted);
}

void MeshLayer::record(VkCommandBuffer cmd, const FrameView&) { renderer_impl_->record(cmd, views_); }

LayerFrame MeshLayer::finish(const FrameView&) {
  LayerFrame r;
  const auto c = renderer_impl_->counters();
  meshlets_drawn_ = c.meshlets_drawn;
  triangles_drawn_ = c.triangles_drawn;
  uint32_t resident = 0, missing = 0;
  for (uint32_t pg : needed_) {
    if (failed_[pg]) continue;
    if (renderer_impl_->resident(pg))
      ++resident;
    else
      ++missing;
  }
  r.missing = missing;
  r.all_visible = missing == 0;
  // Every page slot holds a page this view draws and more are needed: the budget is full.
  r.budget_full = missing > 0 && resident >= renderer_impl_->capacity();
  return r;
}

LayerPicture MeshLayer::picture() const {
  LayerPicture p;
  p.image = renderer_impl_->color().image;  // a layer per eye
  p.layer_step = 1;
  p.color = renderer_impl_->color().view;
  p.position = renderer_impl_->position().view;
  return p;
}

void MeshLayer::wait_ready(int ms) {
  if (streamer_->busy()) streamer_->wait_ready(ms);
}

void MeshLayer::stats(nlohmann::json& j) const {
  j["meshlets_total"] = mesh_.meshlets().size();
  j["meshlets_drawn"] = meshlets_drawn_;
  j["triangles_drawn"] = triangles_drawn_;
  j["mesh_renderer"] = renderer_;
  j["triangles_total"] = mesh_.params().triangle_count;
  j["pages_total"] = mesh_.pages().size();
  j["pages_visible"] = pages_visible_;
  j["pages_resident"] = cache_->resident();
  j["pages_uploaded"] = pages_uploaded_;
  j["pages_reuploaded"] = pages_reuploaded_;
  j["page_slot_bytes"] = MeshRenderer::slot_bytes(mesh_);
  j["pages_capacity"] = renderer_impl_->capacity();
}

void mesh_layer_stats_absent(nlohmann::json& j) {
  for (const char* k : {"meshlets_total", "meshlets_drawn", "triangles_drawn"}) j[k] = uint64_t(0);
}

}  // namespace sokudo
