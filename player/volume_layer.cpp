#include "player/volume_layer.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "formats/archive/volume_view.h"
#include "player/brick_cells.h"
#include "player/residency_atlas.h"
#include "player/residency_sparse.h"
#include "shaders/config.h"

namespace sokudo {

namespace {
// Page-table entries of a time step: every brick of every level the shader can address.
uint64_t page_entries(const VolumeView& v, uint32_t t) {
  uint64_t n = 0;
  for (uint32_t l = 0; l < std::min<uint32_t>(v.levels(), SOKUDO_MAX_LEVELS); ++l) n += v.level(t, l).brick_count;
  return n;
}
// The page table and the brick table are dense per brick with 32-bit entry numbers: a volume with
// more bricks over its levels (a paged archive of 65536^3 voxels) is refused, not wrapped.
Status check_addressable(const VolumeView& v, uint32_t t) {
  const uint64_t n = page_entries(v, t);
  if (n < UINT32_MAX) return Status::ok();
  return error(ErrorCode::kUnsupported, "the volume has " + std::to_string(n) +
                                            " bricks over its levels; the player's page table holds at most " +
                                            std::to_string(UINT32_MAX - 1));
}
// The store less what the resident bricks' cell ranges take (VolumeRenderer::cell_bytes): a brick
// holds at least its own voxels (16-bit) in either residency.
uint64_t store_for_bricks(uint64_t store) {
  const uint64_t brick = uint64_t(SOKUDO_BRICK_X) * SOKUDO_BRICK_Y * SOKUDO_BRICK_Z * 2,
                 cells = VolumeRenderer::cell_bytes(1);
  return store - store / (brick + cells) * cells - cells;
}
}  // namespace

LayerDemand volume_layer_demand(const LayerSource& src, const PlayerSettings& s) {
  const uint64_t fixed = VolumeRenderer::fixed_bytes(page_entries(*src.volume, s.time), s.width, s.height);
  LayerDemand d = volume_demand(s.budget, AtlasResidency::slot_bytes(), fixed, nullptr);
  if (Status st = check_addressable(*src.volume, s.time); !st.is_ok()) d.refused = st.message();
  return d;
}

Result<std::unique_ptr<Layer>> make_sparse_volume_layer(const LayerSetup& su, std::string* cannot_hold) {
  SOKUDO_TRY(check_addressable(*su.source->volume, su.settings->time));
  auto tab = std::make_unique<BrickTable>(*su.source->volume, su.settings->time);
  std::vector<std::array<uint32_t, 3>> grids;
  for (const auto& L : tab->levels()) grids.push_back({L.grid[0], L.grid[1], L.grid[2]});
  std::unique_ptr<Residency> r(
      SparseResidency::create(*su.device, *su.tracker, grids, store_for_bricks(su.store_bytes), cannot_hold));
  if (!r) return std::unique_ptr<Layer>();  // this volume or budget, not the device: the next entry may draw it
  return std::unique_ptr<Layer>(new VolumeLayer(su, std::move(tab), std::move(r), "sparse"));
}

Result<std::unique_ptr<Layer>> make_atlas_volume_layer(const LayerSetup& su, std::string*) {
  const VolumeView& v = *su.source->volume;
  SOKUDO_TRY(check_addressable(v, su.settings->time));
  auto tab = std::make_unique<BrickTable>(v, su.settings->time);
  uint64_t max_bricks = 0;
  for (uint32_t e = 0; e < tab->entries(); ++e) max_bricks += !tab->info(e).uniform;
  max_bricks = std::max<uint64_t>(max_bricks * v.params().timesteps, 1);
  std::unique_ptr<Residency> r(
      AtlasResidency::create(*su.device, *su.tracker, store_for_bricks(su.store_bytes), max_bricks));
  if (!r) return error(ErrorCode::kInvalidArgument, "--budget too small for the brick atlas");
  return std::unique_ptr<Layer>(new VolumeLayer(su, std::move(tab), std::move(r), "atlas"));
}

VolumeLayer::VolumeLayer(const LayerSetup& su, std::unique_ptr<BrickTable> table0, std::unique_ptr<Residency> residency,
                         const char* renderer)
    : device_(*su.device),
      tracker_(*su.tracker),
      settings_(*su.settings),
      view_(*su.source->volume),
      start_(su.start),
      renderer_(renderer),
      over_mesh_(su.below != nullptr),
      residency_(std::move(residency)),
      tf_(*su.tf) {
  const PlayerSettings& s = settings_;
  const auto& prm = view_.params();
  time_ = s.time;
  tables_[time_] = std::move(table0);
  mode_ = s.mode;
  skip_enabled_ = s.skip;
  lod_bias_ = s.lod_bias;
  range_ = value_range_of(view_);
  lo_ = s.window ? s.window->first : prm.value_min;
  hi_ = s.window ? s.window->second : prm.value_max;
  if (!(hi_ > lo_)) hi_ = lo_ + 1;
  const uint32_t entries = table(time_).entries();
  volume_demand(s.budget, AtlasResidency::slot_bytes(), 0, &staging_slots_);
  cache_ = std::make_unique<BrickCache>(residency_->capacity());
  const VkImageView mc = su.below ? su.below->color : VK_NULL_HANDLE;
  const VkImageView mpos = su.below ? su.below->position : VK_NULL_HANDLE;
  renderer_impl_ = std::make_unique<VolumeRenderer>(
      device_, tracker_, *residency_, std::strcmp(renderer, "sparse") == 0, entries, s.width, s.height, mc, mpos);
  renderer_impl_->set_transfer_function(tf_, settings_.step);
  staging_ = vk::create_host_buffer(device_, tracker_, staging_slots_ * AtlasResidency::slot_bytes(),
                                    VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
  streamer_ = std::make_unique<BrickStreamer>(view_, range_, su.threads);
  slot_of_.assign(entries, -1);
  failed_.assign(entries, 0);
  by_voxels_.assign(entries, 0);
}

VolumeLayer::~VolumeLayer() {
  streamer_.reset();
  vkDeviceWaitIdle(device_.device);
  renderer_impl_.reset();
  residency_.reset();
  vk::destroy_buffer(device_, tracker_, staging_);
}

const BrickTable& VolumeLayer::table(uint32_t t) {
  auto& p = tables_[t];
  if (!p) p = std::make_unique<BrickTable>(view_, t);
  return *p;
}

uint32_t VolumeLayer::entry_of(const BrickKey& k) { return table(k.t).levels()[k.level].first + uint32_t(k.index); }

BrickKey VolumeLayer::content_key(uint32_t t, uint32_t e) {
  const BrickTable& tab = table(t);
  BrickKey k = tab.key(e);
  if (view_.timesteps() > 1) k.t = sharing_.source(tab, t, e);
  return k;
}

bool VolumeLayer::current(const BrickKey& k) { return content_key(time_, entry_of(k)) == k; }

void VolumeLayer::evict(uint32_t slot, const BrickKey& k) {
  const uint32_t e = entry_of(k);
  uint32_t b[3];
  table(k.t).brick_coords(e, b);
  residency_->evict(slot, k, b);
  if (current(k)) slot_of_[e] = -1;
}

void VolumeLayer::set_mode(int m) { mode_ = m, skip_dirty_ = true; }
void VolumeLayer::set_window(double lo, double hi) {
  if (hi > lo) lo_ = lo, hi_ = hi, skip_dirty_ = true;
}
void VolumeLayer::set_skip(bool on) { skip_enabled_ = on, skip_dirty_ = true; }
void VolumeLayer::set_transfer(const TransferFunction& tf) {
  tf_ = tf;
  renderer_impl_->set_transfer_function(tf_, settings_.step);
  skip_dirty_ = true;
}

void VolumeLayer::set_time(uint32_t t) {
  if (t >= view_.timesteps() || t == time_) return;
  time_ = t;
  if (!residency_->multi_time())
    for (auto& [s, k] : cache_->evict_if([&](const BrickKey& key) { return !current(key); })) evict(s, k);
  const BrickTable& tab = table(t);
  std::fill(slot_of_.begin(), slot_of_.end(), -1);
  std::fill(failed_.begin(), failed_.end(), 0);
  for (uint32_t e = 0; e < tab.entries(); ++e)
    if (auto s = cache_->find(content_key(t, e))) slot_of_[e] = int32_t(*s);
  requested_.clear();
  skip_dirty_ = true;
}

void VolumeLayer::refresh_skip() {
  SkipRule& r = rule_;
  r.mode = mode_;
  r.lo = lo_, r.hi = hi_;
  r.iso = settings_.iso ? *settings_.iso : 0.5 * (lo_ + hi_);
  r.tf = &tf_;
  r.enabled = leaps_on();
  const BrickTable& t = table(time_);
  skip_ = skip_flags(t, r);
  // Bricks kept only by their neighbours' ranges whose decoded voxels have shown them clear.
  for (uint32_t e = 0; e < t.entries(); ++e) {
    by_voxels_[e] = 0;
    if (skip_[e] || !range_clear(r, t.info(e).omin, t.info(e).omax)) continue;
    const auto it = voxel_range_.find(content_key(time_, e));
    skip_[e] = by_voxels_[e] = it != voxel_range_.end() && voxels_clear(it->second);
  }
  reach_ = skip_reach(t, skip_);
  content_ = content_boxes(t, skip_, r);
  const CellClearRule rule = cell_rule();
  for (uint32_t slot = 0; slot < renderer_impl_->cell_slots(); ++slot)
    cell_runs(renderer_impl_->cell_record(slot), rule);
  // MIP's per-ray test: the largest value a sample inside the brick can take.
  const BrickTable& tab = table(time_);
  uint32_t* mx = renderer_impl_->brick_max();
  for (uint32_t e = 0; e < tab.entries(); ++e) mx[e] = leaps_on() ? range_.to_unorm(tab.info(e).dmax) : 0xffffu;
  skip_dirty_ = false;
}

bool VolumeLayer::leaps_on() const {
  // iso compares each sample with the one before, which a leap forgets; the leaps are built for
  // steps of at most a voxel (with coarser ones, images with and without them were seen to differ).
  return skip_enabled_ && !(mode_ == SOKUDO_MODE_ISO && settings_.step > 1);
}

bool VolumeLayer::off_march_reads() const {
  return rule_.mode == SOKUDO_MODE_ISO || (rule_.mode == SOKUDO_MODE_DVR && shaded(settings_));
}

bool VolumeLayer::voxels_clear(const VoxelRange& v) const {
  // Gradients read one voxel off a sample: with them, two voxels around the brick count.
  const uint32_t range = off_march_reads() ? v.two : v.one;
  const double span = range_.hi - range_.lo;
  const double lo = range_.lo + double(range & 0xffffu) / 65535.0 * span;
  const double hi = range_.lo + double(range >> 16) / 65535.0 * span;
  // dvr also with the cells' margin for the shader's float mapping (player/brick_cells.h).
  return range_clear(rule_, lo, hi) && (rule_.mode != SOKUDO_MODE_DVR || cell_range_clear(range, cell_rule()));
}

bool VolumeLayer::skip_by_voxels(const StreamedBrick& b, uint32_t e) {
  const BrickInfo& own = table(b.key.t).info(e);
  if (!range_clear(rule_, own.omin, own.omax)) return false;  // never clear by its voxels either
  const VoxelRange v{b.cells[SOKUDO_CELLS_PER_BRICK], b.range2};
  voxel_range_[b.key] = v;
  if (!current(b.key) || !voxels_clear(v)) return false;
  if (!skip_[e]) skip_[e] = 1, by_voxels_[e] = 1, skip_grew_ = true, ++bricks_clear_by_voxels_;
  return true;
}

// The window mapping the rays use (unorm -> window units) and where the transfer function is
// clear: the uniforms' values and the dvr cell runs' rule (player/brick_cells.h).
CellClearRule VolumeLayer::cell_rule() const {
  CellClearRule r;
  r.scale = (range_.hi - range_.lo) / (hi_ - lo_), r.offset = (range_.lo - lo_) / (hi_ - lo_);
  const auto clear = tf_.clear_ends();
  r.below = clear.below, r.above = clear.above;
  return r;
}

uint32_t VolumeLayer::slot_code(uint32_t slot, const uint32_t grid[2]) {
  return ((slot % grid[0]) | ((slot / grid[0]) % grid[1]) << 8 | (slot / (grid[0] * grid[1])) << 16)
         << SOKUDO_PT_SLOT_SHIFT;
}

void VolumeLayer::write_page_table() {
  const BrickTable& tab = table(time_);
  uint32_t* pt = renderer_impl_->page_table();
  // Where each entry's region has data: its own slot or value, else its parent's, `up` levels
  // above (entries of coarser levels come later in the table, so they are resolved first).
  source_.resize(tab.entries());
  uint32_t grid[2];  // the slot grid, for slot_code
  float inv[3];
  residency_->atlas_geometry(grid, inv);
  const PageSource nothing{0, SOKUDO_PT_FALLBACK_CONSTANT | uint32_t(range_.to_unorm(view_.params().empty_fill))
                                                                << SOKUDO_PT_VALUE_SHIFT};
  for (uint32_t e = tab.entries(); e-- > 0;) {
    const auto& inf = tab.info(e);
    uint32_t v;
    if (slot_of_[e] >= 0) {
      source_[e] = {0, slot_code(uint32_t(slot_of_[e]), grid)};
      v = SOKUDO_PT_RESIDENT | source_[e].bits;
    } else if (inf.uniform || failed_[e] == kUnreadable) {
      const double val = failed_[e] ? view_.params().empty_fill : inf.value;
      v = SOKUDO_PT_CONSTANT | uint32_t(range_.to_unorm(val)) << SOKUDO_PT_VALUE_SHIFT;
      source_[e] = {0, SOKUDO_PT_FALLBACK_CONSTANT | v};
    } else {
      const uint32_t p = tab.parent(e);
      source_[e] = p == BrickTable::kNoParent ? nothing : PageSource{source_[p].up + 1, source_[p].bits};
      v = (failed_[e] == kNoMemory ? SOKUDO_PT_COARSER : SOKUDO_PT_MISSING) | source_[e].up << SOKUDO_PT_UP_SHIFT |
          (source_[e].bits & ~SOKUDO_PT_STATE_MASK);
    }
    // A skipped entry that holds its own data (resident, constant: bits 3-7 free) says how far up
    // the skipped region reaches; a missing one keeps its fallback there (the iso gradient may
    // still read it) and is left brick by brick.
    const bool own =
        (v & SOKUDO_PT_STATE_MASK) == SOKUDO_PT_RESIDENT || (v & SOKUDO_PT_STATE_MASK) == SOKUDO_PT_CONSTANT;
    if (skip_[e]) v |= SOKUDO_PT_SKIP | (own ? uint32_t(reach_[e]) << SOKUDO_PT_UP_SHIFT : 0u);
    pt[e] = v;
  }
}

std::vector<uint32_t> VolumeLayer::select_at(const FrameView& f, const ViewQuery& q, size_t* visible) {
  // Every eye's bricks, each entry once. A contiguous residency (sparse) filters near a face
  // from the neighbour's texels in the same image, so those neighbours are part of the working
  // set too: counting them here lets the LOD coarsen until they fit as well.
  const BrickTable& tab = table(time_);
  std::vector<uint32_t> all;
  std::vector<uint8_t> seen(tab.entries(), 0);
  for (const auto& r : f.rays) {
    ViewQuery e = q;
    e.rays = r;
    for (uint32_t i : select_visible(tab, skip_, e))
      if (!seen[i]) seen[i] = 1, all.push_back(i);
  }
  *visible = all.size();
  if (residency_->contiguous()) {
    const std::vector<uint32_t> in_view = all;
    for (const auto& r : f.rays) {
      ViewQuery e = q;
      e.rays = r;
      for (uint32_t i : filter_support(tab, in_view, e))
        if (!seen[i]) seen[i] = 1, all.push_back(i);
    }
  }
  return all;
}

std::vector<uint32_t> VolumeLayer::select_with_lod(const FrameView& f) {
  const BrickTable& tab = table(time_);
  const int nl = int(tab.levels().size());
  ViewQuery q;
  q.rays = f.rays[0];
  q.width = f.width, q.height = f.height;
  if (settings_.clip)
    for (int i = 0; i < 3; ++i)
      q.clip_lo[i] = (*settings_.clip)[size_t(i)], q.clip_hi[i] = (*settings_.clip)[size_t(i) + 3];
  q.lod_bias = lod_bias_;
  const uint32_t cap = cache_->capacity();
  size_t visible = 0;  // of the last selection, neighbours not counted
  // Headroom (90% to coarsen, 85% to refine) only matters when the store cannot hold every brick
  // of the time step that needs a slot; when it can, the view's own level is always used.
  const bool everything_fits = cap >= tab.slot_bricks(residency_->contiguous());
  const uint64_t coarsen_above = everything_fits ? UINT64_MAX : cap * 9ull / 10;
  const uint64_t refine_within = everything_fits ? UINT64_MAX : cap * 85ull / 100;
  std::vector<uint32_t> needed = select_at(f, q, &visible);
  while (needed.size() > coarsen_above && q.lod_bias < nl - 1) {
    q.lod_bias += 1;
    needed = select_at(f, q, &visible);
  }
  while (q.lod_bias > settings_.lod_bias && (q.lod_bias == lod_bias_ || everything_fits)) {
    ViewQuery finer = q;
    finer.lod_bias = std::max(settings_.lod_bias, q.lod_bias - 1);
    const size_t coarser_visible = visible;
    auto fine = select_at(f, finer, &visible);
    if (fine.size() > refine_within) {
      visible = coarser_visible;
      break;
    }
    q = finer, needed = std::move(fine);
    if (!everything_fits) break;  // one level per frame under pressure
  }
  lod_bias_ = q.lod_bias;
  bricks_visible_ = visible;
  return needed;
}

std::vector<BrickKey> VolumeLayer::wanted_bricks(const std::vector<uint32_t>& needed, uint64_t frame) {
  const BrickTable& tab = table(time_);
  const bool contiguous = residency_->contiguous();
  std::vector<BrickKey> wanted;
  std::vector<uint8_t> listed(tab.entries(), 0);
  auto want = [&](uint32_t e) {
    const bool needs_slot = contiguous ? !tab.info(e).uniform2 : !tab.info(e).uniform;
    if (listed[e] || !needs_slot || failed_[e]) return;
    listed[e] = 1;
    if (slot_of_[e] >= 0)
      cache_->touch(uint32_t(slot_of_[e]), frame);
    else
      wanted.push_back(content_key(time_, e));
  };
  // The coarsest level first: it is what a missing brick falls back to.
  for (uint32_t e = tab.levels().back().first; e < tab.entries(); ++e)
    if (!skip_[e]) want(e);
  for (uint32_t e : needed) want(e);
  // The rays' reports from before a brick was found clear by its voxels (or made from coarser
  // data meanwhile) do not want it: no read of a complete frame reaches it.
  for (uint32_t e : requested_)
    if (contiguous || !by_voxels_[e]) want(e);
  return wanted;
}

bool VolumeLayer::take_one(StreamedBrick& b, uint32_t staged, uint64_t frame) {
  const uint32_t e = entry_of(b.key);
  if (b.failed) {
    if (current(b.key)) failed_[e] = kUnreadable;
    // Log each unreadable brick once per session: several requests for it (its own and as a
    // neighbour) can be in flight, and revisiting a time step requests it again.
    if (logged_failures_.insert((uint64_t(b.key.t) << 32) | e).second)
      std::fprintf(stderr, "sokudo-play: brick t=%u level=%u #%llu unreadable, shown empty: %s\n", b.key.t, b.key.level,
                   (unsigned long long)b.key.index, b.error.c_str());
    return false;
  }
  if (cache_->find(b.key)) return false;
  // Atlas: a brick clear by its voxels is never read. A contiguous residency keeps it for its
  // neighbours' filtering (filter_support), but the rays leap it all the same.
  if (skip_by_voxels(b, e) && !residency_->contiguous()) return false;
  const bool now = current(b.key);
  if (!now && (!residency_->multi_time() || cache_->resident() >= cache_->capacity())) return false;
  auto a = cache_->allocate(b.key, now ? frame : 0, frame);
  if (!a) {  // everything resident is in use this frame
    // At the coarsest level nothing can make room: the view needs more than the budget holds.
    if (lod_bias_ >= int(table(time_).levels().size()) - 1) slots_exhausted_ = true;
    return false;
  }
  if (a->evicted) evict(a->slot, *a->evicted);
  const uint64_t slot_bytes = AtlasResidency::slot_bytes();
  StagedBrick sb;
  sb.slot = a->slot;
  sb.key = b.key;
  table(b.key.t).brick_coords(e, sb.brick);
  sb.staging_offset = staged * slot_bytes;
  std::memcpy(static_cast<uint8_t*>(staging_.mapped) + sb.staging_offset, b.voxels.data(), slot_bytes);
  renderer_impl_->set_cells(a->slot, b.cells);
  cell_runs(renderer_impl_->cell_record(a->slot), cell_rule());
  if (!residency_->place(sb)) {  // no memory for it (logged by the backend): drawn from coarser levels
    drop_unplaced({b.key});
    return false;
  }
  if (now) slot_of_[e] = int32_t(a->slot);
  ++bricks_uploaded_;
  if (!ever_uploaded_.insert(b.key).second) ++bricks_reuploaded_;
  return true;
}

void VolumeLayer::take_finished(uint64_t frame) {
  uint32_t staged = 0;
  for (auto& b : streamer_->take(staging_slots_))
    if (take_one(b, staged, frame)) ++staged;
}

void VolumeLayer::stream(const FrameView& f) {
  if (skip_dirty_) refresh_skip();
  slots_exhausted_ = false;
  // Visibility, coarsening the LOD while the working set does not fit the residency.
  needed_ = select_with_lod(f);
  std::vector<BrickKey> wanted = wanted_bricks(needed_, f.frame);
  // Unseen bricks leave (LRU age), then the finished bricks come in.
  for (auto& [s, k] : cache_->evict_unseen(f.frame, settings_.evict_after)) evict(s, k);
  take_finished(f.frame);
  if (skip_grew_) {  // bricks clear by their voxels joined the skipped set
    reach_ = skip_reach(table(time_), skip_);
    content_ = content_boxes(table(time_), skip_, rule_);
    skip_grew_ = false;
    // No longer wanted by the atlas (a contiguous residency still filters from them).
    if (!residency_->contiguous())
      wanted.erase(std::remove_if(wanted.begin(), wanted.end(),
                                  [&](const BrickKey& k) { return current(k) && by_voxels_[entry_of(k)]; }),
                   wanted.end());
  }
  wants_ = !wanted.empty();
  // Prefetch the next time step's bricks for this view once the current one is satisfied.
  if (wanted.empty() && view_.timesteps() > 1 && residency_->multi_time()) {
    const uint32_t next = (time_ + 1) % view_.timesteps();
    const BrickTable& nt = table(next);
    for (uint32_t e : needed_) {
      if (nt.info(e).uniform || failed_[e]) continue;
      const BrickKey k = content_key(next, e);
      if (!cache_->find(k)) wanted.push_back(k);
    }
  }
  if (!wanted.empty() && first_request_ms_ < 0) first_request_ms_ = ms_since(start_);
  streamer_->want(wanted);
  write_page_table();

  renderer_impl_->clear_feedback();
  if (auto unbound = residency_->flush_binds(); !unbound.empty()) {
    drop_unplaced(unbound);
    write_page_table();
  }
  u_ = uniforms(f);
}

void VolumeLayer::drop_unplaced(const std::vector<BrickKey>& keys) {
  // Not retried this session (like an unreadable brick): the frame completes from the coarser
  // levels the rays fall back to.
  for (const BrickKey& k : keys) {
    cache_->evict_if([&](const BrickKey& c) { return c == k; });
    if (!current(k)) continue;
    const uint32_t e = entry_of(k);
    slot_of_[e] = -1;
    failed_[e] = kNoMemory;
  }
}

// Spacing relative to the smallest (the shader's world scale) and the key light: towards the
// upper left of the picture and the viewer, (-0.5 right, -0.6 down, -1 forward) in the camera's
// world frame, whose axes the rays carry in voxel space.
void VolumeLayer::set_world_lighting(FrameUniforms& u, const FrameView& f) const {
  const auto& prm = view_.params();
  glm::dvec3 sp(1);
  for (int a = 0; a < 3; ++a)
    if (std::isfinite(prm.spacing[a]) && prm.spacing[a] > 0) sp[a] = prm.spacing[a];
  const double smallest = std::min({sp.x, sp.y, sp.z});
  u.world_rel = sp / smallest;
  u.anisotropic = u.world_rel != glm::dvec3(1);
  u.shade = shaded(settings_);
  if (f.rays.empty()) return;
  const RaySetup& r = f.rays[0];
  const glm::dvec3 fwd = glm::normalize(r.forward * sp), right = glm::normalize(r.du * sp);
  const glm::dvec3 down = glm::normalize(r.dv * sp);
  u.key_light = glm::normalize(-0.5 * right - 0.6 * down - fwd);
}

FrameUniforms VolumeLayer::uniforms(const FrameView& f) {
  FrameUniforms u;
  const BrickTable& tab = table(time_);
  const int nl = int(tab.levels().size());
  const auto& prm = view_.params();
  u.dims[0] = double(prm.dims[0]), u.dims[1] = double(prm.dims[1]), u.dims[2] = double(prm.dims[2]);
  u.levels = uint32_t(nl);
  if (settings_.clip) {
    u.clip_lo = {(*settings_.clip)[0], (*settings_.clip)[1], (*settings_.clip)[2]};
    u.clip_hi = {(*settings_.clip)[3], (*settings_.clip)[4], (*settings_.clip)[5]};
  }
  u.step = settings_.step;
  u.jitter = settings_.jitter;
  set_world_lighting(u, f);
  const double iso = settings_.iso ? *settings_.iso : 0.5 * (lo_ + hi_);
  u.iso_window = (iso - lo_) / (hi_ - lo_);
  // window units = (phys - lo) / (hi - lo), phys = range.lo + unorm * (range.hi - range.lo)
  const CellClearRule rule = cell_rule();
  u.window_scale = rule.scale, u.window_offset = rule.offset;
  u.lod_bias = lod_bias_;
  u.cells = leaps_on();
  u.cell_cache = skip_enabled_;  // --no-skip: the plain marcher, every sample looked up
  u.clear_below = rule.below, u.clear_above = rule.above;
  // The content box of the levels this view's rays can sample (up to the level at the farthest
  // corner of the volume).
  int lmax = 0;
  for (const RaySetup& r : f.rays) {
    ViewQuery q;
    q.rays = r, q.lod_bias = lod_bias_;
    double far = 0;
    for (int c = 0; c < 8; ++c)
      far = std::max(
          far, glm::length(glm::dvec3(c & 1 ? u.dims[0] : 0, c & 2 ? u.dims[1] : 0, c & 4 ? u.dims[2] : 0) - r.eye));
    lmax = std::max(lmax, lod_at(q, far, int(content_.size())));
  }
  Box box;
  for (int l = 0; l <= lmax && l < int(content_.size()); ++l)
    box.lo = glm::min(box.lo, content_[size_t(l)].lo), box.hi = glm::max(box.hi, content_[size_t(l)].hi);
  u.content_lo = box.lo, u.content_hi = box.hi;
  for (const Box& b : content_) u.level_content_lo.push_back(b.lo), u.level_content_hi.push_back(b.hi);
  u.frame = uint32_t(f.frame);
  for (int l = 0; l < nl; ++l) {
    const auto& L = tab.levels()[size_t(l)];
    u.level_grid.push_back({L.grid[0], L.grid[1], L.grid[2], L.first});
    u.level_scale.push_back({float(L.dims[0]), float(L.dims[1]), float(L.dims[2]), float(std::ldexp(1.0, -l))});
  }
  return u;
}

void VolumeLayer::record(VkCommandBuffer cmd, const FrameView&) { record_uploads(cmd); }

void VolumeLayer::record_uploads(VkCommandBuffer cmd) { residency_->record_uploads(cmd, staging_.buffer); }

void VolumeLayer::record_warm_up(VkCommandBuffer cmd, const FrameView& f) {
  // Over a mesh the march reads the mesh layer's images, which only its first frame prepares.
  if (!over_mesh_) renderer_impl_->record(cmd, mode_, f.rays[0], u_, -1, true);
}

void VolumeLayer::record_eye(VkCommandBuffer cmd, const FrameView& f, uint32_t eye) {
  renderer_impl_->record(cmd, mode_, f.rays[eye], u_, over_mesh_ ? int(eye) : -1);
}

LayerFrame VolumeLayer::finish(const FrameView&) {
  LayerFrame r;
  const BrickTable& tab = table(time_);
  const uint32_t* fb = renderer_impl_->feedback();
  // The rays flag the entries they wanted and found missing (no counter: an atomic per sample
  // would cost every lane of a CPU device's SIMD group).
  requested_.clear();
  for (uint32_t e = 0; e < tab.entries(); ++e)
    if (fb[1 + e]) requested_.push_back(e);
  r.missing = uint32_t(requested_.size());
  // A brick found clear by its voxels since needed_ was made is not needed by the atlas.
  const bool contiguous = residency_->contiguous();
  for (uint32_t e : needed_)
    if (slot_of_[e] < 0 && !failed_[e] && (contiguous || !by_voxels_[e])) r.all_visible = false;
  r.budget_full = slots_exhausted_;
  return r;
}

LayerPicture VolumeLayer::picture() const {
  LayerPicture p;
  p.image = renderer_impl_->output_image();  // one image: each eye is drawn after the last was read
  return p;
}

void VolumeLayer::wait_ready(int ms) {
  if (streamer_->busy()) streamer_->wait_ready(ms);
}

void VolumeLayer::stats(nlohmann::json& j) const {
  j["first_request_ms"] = first_request_ms_;
  j["bricks_visible"] = bricks_visible_;
  j["bricks_resident"] = cache_->resident();
  j["bricks_uploaded"] = bricks_uploaded_;
  j["bricks_reuploaded"] = bricks_reuploaded_;
  // Bricks (of every level) whose every sample is known not to contribute under the current mode
  // and transfer function: what empty-space skipping leaps over (0 with --no-skip).
  j["bricks_skippable"] = uint64_t(std::count(skip_.begin(), skip_.end(), uint8_t(1)));
  // Bricks the ranges did not skip whose decoded voxels have shown them clear, so far.
  j["bricks_clear_by_voxels"] = bricks_clear_by_voxels_;
  j["lod_bias"] = lod_bias_;
}

void volume_layer_stats_absent(nlohmann::json& j) {
  j["first_request_ms"] = -1.0;
  for (const char* k : {"bricks_visible", "bricks_resident", "bricks_uploaded", "bricks_reuploaded", "bricks_skippable",
                        "bricks_clear_by_voxels"})
    j[k] = uint64_t(0);
}

}  // namespace sokudo
