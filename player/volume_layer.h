// VolumeLayer: one volume object streamed and ray-marched.
//   archive (mapped) -> BrickStreamer (workers) -> BrickCache + Residency (atlas | sparse)
//   -> page table -> VolumeRenderer (ray march; over the picture below, stopping at its surfaces)
// Bricks missing at the view's level are drawn from coarser levels; the rays report the misses
// they met, which are requested next frame. Built by the registry's "sparse" and "atlas" entries.
#pragma once

#include <map>
#include <memory>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "formats/archive/volume_view.h"
#include "player/brick_cache.h"
#include "player/brick_cells.h"
#include "player/brick_streamer.h"
#include "player/layer.h"
#include "player/residency.h"
#include "player/time_sharing.h"
#include "player/volume_renderer.h"

namespace sokudo {

class VolumeLayer final : public Layer {
 public:
  // residency: a backend made for this volume and setup.store_bytes; table: the brick table of
  // the first time step (the factory built it to size the backend).
  VolumeLayer(const LayerSetup& setup, std::unique_ptr<BrickTable> table, std::unique_ptr<Residency> residency,
              const char* renderer);
  ~VolumeLayer() override;

  void stream(const FrameView& f) override;
  void record(VkCommandBuffer cmd, const FrameView& f) override;
  void record_uploads(VkCommandBuffer cmd) override;
  void record_warm_up(VkCommandBuffer cmd, const FrameView& f) override;
  uint64_t uploaded() const override { return bricks_uploaded_ + bricks_clear_by_voxels_; }
  bool wants() const override { return wants_; }
  void record_eye(VkCommandBuffer cmd, const FrameView& f, uint32_t eye) override;
  LayerFrame finish(const FrameView& f) override;
  LayerPicture picture() const override;
  void stats(nlohmann::json& j) const override;
  const char* renderer() const override { return renderer_; }
  const char* residency() const override { return residency_->name(); }
  uint32_t resident() const override { return cache_->resident(); }
  size_t streaming() const override { return streamer_->busy(); }
  uint64_t bytes_streamed() const override { return streamer_->bytes_streamed(); }
  void wait_ready(int ms) override;

  // Interactive changes (take effect next frame).
  void set_mode(int m);
  int mode() const { return mode_; }
  void set_window(double lo, double hi);
  std::pair<double, double> window() const { return {lo_, hi_}; }
  void set_transfer(const TransferFunction& tf);
  void set_time(uint32_t t);
  uint32_t time() const { return time_; }
  uint32_t timesteps() const { return view_.timesteps(); }
  void set_skip(bool on);
  double lod_bias() const { return lod_bias_; }

 private:
  // Per page entry of the current time step: 0, or why it is never streamed again this session.
  enum : uint8_t { kUnreadable = 1 /* shown empty */, kNoMemory = 2 /* drawn from coarser levels */ };

  const BrickTable& table(uint32_t t);
  uint32_t entry_of(const BrickKey& k);
  // The slot key of brick e in step t: its time is the first step of the run over which the brick
  // and its neighbours repeat (player/time_sharing.h), so a repeated brick is streamed once.
  BrickKey content_key(uint32_t t, uint32_t e);
  bool current(const BrickKey& k);  // k is what the current step draws at its entry
  void evict(uint32_t slot, const BrickKey& k);
  void refresh_skip();
  // A brick whose own range is clear is kept by the ranges when a neighbour's is not (its samples
  // near a face read that neighbour's voxels). Its decoded block (its voxels and the one-voxel
  // apron: every value its samples read) decides then: clear, it joins the skipped set (true).
  bool skip_by_voxels(const StreamedBrick& b, uint32_t e);
  // Packed unorm ranges (min | max << 16) of a decoded brick with one and with two voxels around.
  struct VoxelRange {
    uint32_t one, two;
  };
  bool voxels_clear(const VoxelRange& v) const;  // under rule_
  bool off_march_reads() const;                  // rule_'s rays read off the march (gradients)
  bool leaps_on() const;                         // skipping asked for, and exact for the mode and step
  CellClearRule cell_rule() const;
  void write_page_table();
  static uint32_t slot_code(uint32_t slot, const uint32_t grid[2]);  // a resident entry's slot bits (config.h)
  // The view's bricks (every eye, each once; with a contiguous residency the filter neighbours
  // too) at the LOD the residency can hold; sets lod_bias_ and the visible count.
  std::vector<uint32_t> select_with_lod(const FrameView& f);
  std::vector<uint32_t> select_at(const FrameView& f, const ViewQuery& q, size_t* visible);
  // The bricks to request, in priority order: the coarsest level, the view, the rays' misses.
  std::vector<BrickKey> wanted_bricks(const std::vector<uint32_t>& needed, uint64_t frame);
  // The bricks the workers finished, into slots and staging.
  void take_finished(uint64_t frame);
  bool take_one(StreamedBrick& b, uint32_t staged, uint64_t frame);
  // Bricks the residency could not make resident (out of memory): out of the cache, marked failed.
  void drop_unplaced(const std::vector<BrickKey>& keys);
  FrameUniforms uniforms(const FrameView& f);
  void set_world_lighting(FrameUniforms& u, const FrameView& f) const;

  const vk::Device& device_;
  vk::MemoryTracker& tracker_;
  const PlayerSettings& settings_;
  const VolumeView& view_;
  std::chrono::steady_clock::time_point start_;
  const char* renderer_;
  bool over_mesh_;  // the picture below has surfaces the rays stop at
  std::unique_ptr<Residency> residency_;
  std::unique_ptr<VolumeRenderer> renderer_impl_;
  std::unique_ptr<BrickCache> cache_;
  std::unique_ptr<BrickStreamer> streamer_;
  vk::Buffer staging_;
  uint32_t staging_slots_ = 0;
  ValueRange range_;
  std::map<uint32_t, std::unique_ptr<BrickTable>> tables_;
  TimeSharing sharing_{view_};
  SkipRule rule_;  // what skip_ was computed under
  std::vector<uint8_t> skip_;
  // Content key -> its voxel ranges, for the bricks whose own range was clear when they were
  // decoded: what skip_by_voxels saw, kept across rule changes.
  std::unordered_map<BrickKey, VoxelRange, BrickKeyHash> voxel_range_;
  std::vector<uint8_t> by_voxels_;  // current step: skipped because its voxels are clear
  bool skip_grew_ = false;          // skip_by_voxels set flags since reach_ and content_ were made
  uint64_t bricks_clear_by_voxels_ = 0;
  std::vector<uint8_t> reach_;    // skip_reach(skip_): levels up a skipped region reaches
  std::vector<Box> content_;      // content_boxes(skip_)
  std::vector<int32_t> slot_of_;  // current time step: entry -> slot, -1 when not resident
  struct PageSource {
    uint32_t up;    // levels above the entry
    uint32_t bits;  // a slot code, or SOKUDO_PT_FALLBACK_CONSTANT and a value
  };
  std::vector<PageSource> source_;  // write_page_table's scratch: where each entry's data is
  std::vector<uint8_t> failed_;
  std::unordered_set<BrickKey, BrickKeyHash> ever_uploaded_;  // for bricks_reuploaded
  std::unordered_set<uint64_t> logged_failures_;              // (time << 32) | entry of bricks already reported
  std::vector<uint32_t> requested_;                           // from the last frame's feedback
  std::vector<uint32_t> needed_;                              // this frame's visible set
  bool slots_exhausted_ = false;                              // this frame a brick found no slot, at the coarsest level
  bool wants_ = false;  // the last stream() requested bricks of the current time step
  TransferFunction tf_;
  int mode_ = 0;
  double lo_ = 0, hi_ = 1;
  uint32_t time_ = 0;
  bool skip_dirty_ = true, skip_enabled_ = true;
  double lod_bias_ = 0;
  FrameUniforms u_;
  uint64_t bricks_visible_ = 0, bricks_uploaded_ = 0, bricks_reuploaded_ = 0;
  double first_request_ms_ = -1;
};

// The registry's factories: a residency backend for the volume, or nullptr with *cannot_hold set
// when this backend cannot hold this volume or budget (the session then tries the next entry).
Result<std::unique_ptr<Layer>> make_sparse_volume_layer(const LayerSetup& setup, std::string* cannot_hold);
Result<std::unique_ptr<Layer>> make_atlas_volume_layer(const LayerSetup& setup, std::string* cannot_hold);
LayerDemand volume_layer_demand(const LayerSource& src, const PlayerSettings& s);
// The --stats keys of a volume layer, for a scene without one (every key is in every run).
void volume_layer_stats_absent(nlohmann::json& j);

}  // namespace sokudo
