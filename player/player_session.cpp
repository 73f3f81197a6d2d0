#include "player/player_session.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

#include "player/renderer_registry.h"
#include "player/residency_atlas.h"
#include "player/residency_sparse.h"
#include "player/vk_check.h"
#include "shaders/config.h"

namespace sokudo {

namespace {
double ms_since(PlayerSession::Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(PlayerSession::Clock::now() - t).count();
}
}  // namespace

Result<std::unique_ptr<PlayerSession>> PlayerSession::create(const PlayerSettings& s, vk::DeviceOptions dopt,
                                                            Clock::time_point start) {
  std::unique_ptr<PlayerSession> p(new PlayerSession());
  p->settings_ = s;
  p->start_ = start;
  auto ar = Archive::open(s.archive);
  if (!ar) return ar.status();
  p->archive_ = std::move(ar.value());
  auto obj = p->archive_->default_object(uint32_t(sok::ObjectKind::kVolume), s.object);
  if (!obj) return obj.status();
  auto vv = VolumeView::open(*p->archive_, obj.value());
  if (!vv) return vv.status();
  p->view_ = std::move(vv.value());
  const auto& prm = p->view_->params();
  if (s.time >= prm.timesteps)
    return error(ErrorCode::kInvalidArgument, "--time " + std::to_string(s.time) + ": the volume has " +
                                                  std::to_string(prm.timesteps) + " time step(s)");
  p->time_ = s.time;
  p->mode_ = s.mode;
  p->range_ = value_range_of(*p->view_);
  p->lo_ = s.window ? s.window->first : prm.value_min;
  p->hi_ = s.window ? s.window->second : prm.value_max;
  if (!(p->hi_ > p->lo_)) p->hi_ = p->lo_ + 1;
  if (!s.lut_file.empty()) {
    auto tf = load_transfer_lut(s.lut_file);
    if (!tf) return tf.status();
    p->tf_ = tf.value();
  } else {
    auto tf = transfer_preset(s.tf);
    if (!tf) return tf.status();
    p->tf_ = tf.value();
  }
  const double dims[3] = {double(prm.dims[0]), double(prm.dims[1]), double(prm.dims[2])};
  auto cam = make_camera(s.view, dims, s.ortho, s.zoom);
  if (!cam) return cam.status();
  p->camera_ = cam.value();

  dopt.sparse = true;  // enabled where the device has it; the registry decides whether to use it
  dopt.validation = s.validation;
  auto dev = vk::create_device(dopt);
  if (!dev) return dev.status();
  p->device_ = dev.value();
  auto choice = choose_renderer(p->device_, s.renderer);
  if (!choice) return choice.status();
  p->renderer_name_ = choice.value()->name;

  const BrickTable& tab = p->table(p->time_);
  const uint32_t entries = tab.entries();
  // Everything but the brick store is fixed: budget the store with what remains.
  const uint64_t slot = AtlasResidency::slot_bytes();
  p->staging_slots_ = uint32_t(std::clamp<uint64_t>(s.budget / 16 / slot, 2, 32));
  const uint64_t fixed = VolumeRenderer::fixed_bytes(entries, s.width, s.height) + p->staging_slots_ * slot + 65536;
  if (s.budget <= fixed + 4 * slot)
    return error(ErrorCode::kInvalidArgument, "--budget " + std::to_string(s.budget >> 20) +
                                                  " MiB is too small: the image and tables alone take " +
                                                  std::to_string((fixed + 4 * slot + (1 << 20) - 1) >> 20) + " MiB");
  uint64_t max_bricks = 0;
  for (uint32_t e = 0; e < entries; ++e) max_bricks += !tab.info(e).uniform;
  max_bricks = std::max<uint64_t>(max_bricks * prm.timesteps, 1);
  if (p->renderer_name_ == "sparse") {
    std::vector<std::array<uint32_t, 3>> grids;
    for (const auto& L : tab.levels()) grids.push_back({L.grid[0], L.grid[1], L.grid[2]});
    std::string why;
    auto* r = SparseResidency::create(p->device_, p->tracker_, grids, s.budget - fixed, &why);
    if (!r) return error(ErrorCode::kUnsupported, "sparse residency: " + why);
    p->residency_.reset(r);
  } else {
    auto* r = AtlasResidency::create(p->device_, p->tracker_, s.budget - fixed, max_bricks);
    if (!r) return error(ErrorCode::kInvalidArgument, "--budget too small for the brick atlas");
    p->residency_.reset(r);
  }
  p->cache_ = std::make_unique<BrickCache>(p->residency_->capacity());
  p->renderer_ = std::make_unique<VolumeRenderer>(p->device_, p->tracker_, *p->residency_, p->renderer_name_ == "sparse",
                                                  entries, s.width, s.height);
  p->renderer_->set_transfer_function(p->tf_);
  p->staging_ = vk::create_host_buffer(p->device_, p->tracker_, p->staging_slots_ * slot, VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
  p->commands_ = vk::create_commands(p->device_);
  // Leave a core to the frame loop (and, on lavapipe, to the rasteriser threads).
  int threads = s.threads > 0 ? s.threads : int(std::max(1u, std::thread::hardware_concurrency() - 1));
  p->streamer_ = std::make_unique<BrickStreamer>(*p->view_, p->range_, threads);
  p->slot_of_.assign(entries, -1);
  p->failed_.assign(entries, 0);
  return p;
}

PlayerSession::~PlayerSession() {
  streamer_.reset();
  if (device_.device) {
    vkDeviceWaitIdle(device_.device);
    renderer_.reset();
    residency_.reset();
    vk::destroy_buffer(device_, tracker_, staging_);
    vk::destroy_commands(device_, commands_);
    vk::destroy_device(device_);
  }
}

const BrickTable& PlayerSession::table(uint32_t t) {
  auto& p = tables_[t];
  if (!p) p = std::make_unique<BrickTable>(*view_, t);
  return *p;
}

void PlayerSession::set_mode(int m) { mode_ = m, skip_dirty_ = true; }
void PlayerSession::set_window(double lo, double hi) {
  if (hi > lo) lo_ = lo, hi_ = hi, skip_dirty_ = true;
}
void PlayerSession::set_skip(bool on) { settings_.skip = on, skip_dirty_ = true; }
Status PlayerSession::set_transfer(const std::string& preset) {
  auto tf = transfer_preset(preset);
  if (!tf) return tf.status();
  tf_ = tf.value();
  renderer_->set_transfer_function(tf_);
  skip_dirty_ = true;
  return Status::ok();
}

void PlayerSession::set_time(uint32_t t) {
  if (t >= view_->timesteps() || t == time_) return;
  time_ = t;
  if (!residency_->multi_time())
    for (auto& [s, k] : cache_->evict_if([&](const BrickKey& key) { return key.t != t; })) {
      uint32_t b[3];
      table(k.t).brick_coords(table(k.t).levels()[k.level].first + uint32_t(k.index), b);
      residency_->evict(s, k, b);
    }
  const BrickTable& tab = table(t);
  std::fill(slot_of_.begin(), slot_of_.end(), -1);
  std::fill(failed_.begin(), failed_.end(), 0);
  for (uint32_t e = 0; e < tab.entries(); ++e)
    if (auto s = cache_->find(tab.key(e))) slot_of_[e] = int32_t(*s);
  requested_.clear();
  skip_dirty_ = true;
}

void PlayerSession::refresh_skip() {
  SkipRule r;
  r.mode = mode_;
  r.lo = lo_, r.hi = hi_;
  r.iso = settings_.iso ? *settings_.iso : 0.5 * (lo_ + hi_);
  r.tf = &tf_;
  r.enabled = settings_.skip;
  skip_ = skip_flags(table(time_), r);
  skip_dirty_ = false;
}

void PlayerSession::write_page_table() {
  const BrickTable& tab = table(time_);
  uint32_t* pt = renderer_->page_table();
  for (uint32_t e = 0; e < tab.entries(); ++e) {
    const auto& inf = tab.info(e);
    uint32_t v;
    if (slot_of_[e] >= 0) {
      v = SOKUDO_PT_RESIDENT | (uint32_t(slot_of_[e]) << SOKUDO_PT_SLOT_SHIFT);
    } else if (inf.uniform || failed_[e]) {
      const double val = failed_[e] ? view_->params().empty_fill : inf.value;
      v = SOKUDO_PT_CONSTANT | (uint32_t(range_.to_unorm(val)) << SOKUDO_PT_VALUE_SHIFT);
    } else {
      v = SOKUDO_PT_MISSING;
    }
    if (skip_[e]) v |= SOKUDO_PT_SKIP;
    pt[e] = v;
  }
}

PlayerSession::FrameResult PlayerSession::frame(bool readback, const std::function<void(VkCommandBuffer)>& extra,
                                               VkSemaphore wait, VkSemaphore signal) {
  const auto t0 = Clock::now();
  ++frame_;
  if (skip_dirty_) refresh_skip();
  const BrickTable& tab = table(time_);
  const int nl = int(tab.levels().size());
  const uint32_t W = renderer_->width(), H = renderer_->height();

  // Visibility, coarsening the LOD while the working set does not fit the residency.
  ViewQuery q;
  q.rays = ray_setup(camera_, W, H);
  q.width = W, q.height = H;
  if (settings_.clip)
    for (int i = 0; i < 3; ++i) q.clip_lo[i] = (*settings_.clip)[size_t(i)], q.clip_hi[i] = (*settings_.clip)[size_t(i) + 3];
  const uint32_t cap = cache_->capacity();
  q.lod_bias = lod_bias_;
  std::vector<uint32_t> needed = select_visible(tab, skip_, q);
  while (needed.size() > cap * 9 / 10 && q.lod_bias < nl - 1) {
    q.lod_bias += 1;
    needed = select_visible(tab, skip_, q);
  }
  if (q.lod_bias > 0 && q.lod_bias == lod_bias_) {
    ViewQuery finer = q;
    finer.lod_bias -= 1;
    auto f = select_visible(tab, skip_, finer);
    if (f.size() <= cap * 85 / 100) q = finer, needed = std::move(f);
  }
  lod_bias_ = q.lod_bias;
  stats_.bricks_visible = needed.size();

  // Ray-reported misses of the last frame come after the visible set.
  std::vector<BrickKey> wanted;
  std::vector<uint8_t> listed(tab.entries(), 0);
  const bool contiguous = residency_->contiguous();
  auto needs_slot = [&](uint32_t e) { return contiguous ? !tab.info(e).uniform2 : !tab.info(e).uniform; };
  auto want = [&](uint32_t e) {
    if (listed[e] || !needs_slot(e) || failed_[e]) return;
    listed[e] = 1;
    if (slot_of_[e] >= 0) cache_->touch(uint32_t(slot_of_[e]), frame_);
    else wanted.push_back(tab.key(e));
  };
  // The coarsest level first: it is what a missing brick falls back to.
  for (uint32_t e = tab.levels().back().first; e < tab.entries(); ++e)
    if (!skip_[e]) want(e);
  for (uint32_t e : needed) want(e);
  for (uint32_t e : requested_) want(e);
  if (contiguous) {
    // Filtering near a face reads the neighbour's texels from the same image: bind them too.
    std::vector<uint32_t> nb;
    const size_t n = needed.size();
    for (size_t i = 0; i < n; ++i) {
      tab.neighbours(needed[i], nb);
      for (uint32_t e : nb)
        if (!listed[e] && needs_slot(e)) want(e), needed.push_back(e);
    }
  }

  // Unseen bricks leave (LRU age), then the finished bricks come in.
  for (auto& [s, k] : cache_->evict_unseen(frame_, settings_.evict_after)) {
    uint32_t b[3];
    const BrickTable& kt = table(k.t);
    const uint32_t e = kt.levels()[k.level].first + uint32_t(k.index);
    kt.brick_coords(e, b);
    residency_->evict(s, k, b);
    if (k.t == time_) slot_of_[e] = -1;
  }
  uint32_t staged = 0;
  const uint64_t slot_bytes = AtlasResidency::slot_bytes();
  for (auto& b : streamer_->take(staging_slots_)) {
    const BrickTable& kt = table(b.key.t);
    const uint32_t e = kt.levels()[b.key.level].first + uint32_t(b.key.index);
    if (b.failed) {
      if (b.key.t == time_) failed_[e] = 1;
      // Log each unreadable brick once per session: several requests for it (its own and as a
      // neighbour) can be in flight, and revisiting a time step requests it again.
      if (!logged_failures_.insert((uint64_t(b.key.t) << 32) | e).second) continue;
      std::fprintf(stderr, "sokudo-play: brick t=%u level=%u #%llu unreadable, shown empty: %s\n", b.key.t, b.key.level,
                   (unsigned long long)b.key.index, b.error.c_str());
      continue;
    }
    if (cache_->find(b.key)) continue;
    const bool current = b.key.t == time_;
    if (!current && (!residency_->multi_time() || cache_->resident() >= cache_->capacity())) continue;
    auto a = cache_->allocate(b.key, current ? frame_ : 0, frame_);
    if (!a) continue;  // everything resident is in use this frame
    if (a->evicted) {
      const BrickTable& et = table(a->evicted->t);
      const uint32_t ee = et.levels()[a->evicted->level].first + uint32_t(a->evicted->index);
      uint32_t eb[3];
      et.brick_coords(ee, eb);
      residency_->evict(a->slot, *a->evicted, eb);
      if (a->evicted->t == time_) slot_of_[ee] = -1;
    }
    StagedBrick sb;
    sb.slot = a->slot;
    sb.key = b.key;
    kt.brick_coords(e, sb.brick);
    sb.staging_offset = staged * slot_bytes;
    std::memcpy(static_cast<uint8_t*>(staging_.mapped) + sb.staging_offset, b.voxels.data(), slot_bytes);
    residency_->place(sb);
    if (current) slot_of_[e] = int32_t(a->slot);
    ++staged;
    ++stats_.bricks_uploaded;
  }
  // Prefetch the next time step's bricks for this view once the current one is satisfied.
  if (wanted.empty() && view_->timesteps() > 1 && residency_->multi_time()) {
    const uint32_t tn = (time_ + 1) % view_->timesteps();
    const BrickTable& nt = table(tn);
    for (uint32_t e : needed)
      if (!nt.info(e).uniform && !failed_[e] && !cache_->find(nt.key(e))) wanted.push_back(nt.key(e));
  }
  streamer_->want(wanted);

  write_page_table();
  renderer_->clear_feedback();
  residency_->flush_binds();

  FrameUniforms u;
  const auto& prm = view_->params();
  u.dims[0] = double(prm.dims[0]), u.dims[1] = double(prm.dims[1]), u.dims[2] = double(prm.dims[2]);
  u.levels = uint32_t(nl);
  if (settings_.clip) {
    u.clip_lo = {(*settings_.clip)[0], (*settings_.clip)[1], (*settings_.clip)[2]};
    u.clip_hi = {(*settings_.clip)[3], (*settings_.clip)[4], (*settings_.clip)[5]};
  }
  u.step = settings_.step;
  u.jitter = settings_.jitter;
  const double iso = settings_.iso ? *settings_.iso : 0.5 * (lo_ + hi_);
  u.iso_window = (iso - lo_) / (hi_ - lo_);
  // window units = (phys - lo) / (hi - lo), phys = range.lo + unorm * (range.hi - range.lo)
  u.window_scale = (range_.hi - range_.lo) / (hi_ - lo_);
  u.window_offset = (range_.lo - lo_) / (hi_ - lo_);
  u.empty_unorm = range_.to_unorm(prm.empty_fill) / 65535.0;
  u.lod_bias = lod_bias_;
  u.frame = uint32_t(frame_);
  for (int l = 0; l < nl; ++l) {
    const auto& L = tab.levels()[size_t(l)];
    u.level_grid.push_back({L.grid[0], L.grid[1], L.grid[2], L.first});
    u.level_scale.push_back({float(L.dims[0]), float(L.dims[1]), float(L.dims[2]), float(std::ldexp(1.0, -l))});
  }
  vk::begin(device_, commands_);
  residency_->record_uploads(commands_.cmd, staging_.buffer);
  renderer_->record(commands_.cmd, mode_, q.rays, u);
  if (readback) renderer_->record_readback(commands_.cmd);
  if (extra) extra(commands_.cmd);
  vk::submit_and_wait(device_, commands_, wait, VK_PIPELINE_STAGE_TRANSFER_BIT, signal);

  FrameResult r;
  const uint32_t* fb = renderer_->feedback();
  r.missing = fb[0];
  requested_.clear();
  if (r.missing)
    for (uint32_t e = 0; e < tab.entries(); ++e)
      if (fb[1 + e]) requested_.push_back(e);
  // Complete: no ray met a missing brick and every visible brick was resident.
  bool all_visible = true;
  for (uint32_t e : needed)
    if (slot_of_[e] < 0 && !failed_[e]) all_visible = false;
  r.complete = r.missing == 0 && all_visible;
  r.ms = ms_since(t0);
  stats_.frame_ms.push_back(r.ms);
  if (r.complete && stats_.first_complete_ms < 0) stats_.first_complete_ms = ms_since(start_);
  return r;
}

std::string PlayerSession::stats_json() const {
  auto pct = [&](double p) {
    if (stats_.frame_ms.empty()) return 0.0;
    std::vector<double> v = stats_.frame_ms;
    std::sort(v.begin(), v.end());
    const size_t i = std::min(v.size() - 1, size_t(std::ceil(p * double(v.size()))) - (p > 0 ? 1 : 0));
    return v[i];
  };
  nlohmann::json j;
  j["renderer"] = renderer_name_;
  j["residency"] = residency_->name();
  j["frames"] = stats_.frame_ms.size();
  j["frame_ms_p50"] = pct(0.5);
  j["frame_ms_p95"] = pct(0.95);
  j["first_complete_frame_ms"] = stats_.first_complete_ms;
  j["bricks_visible"] = stats_.bricks_visible;
  j["bricks_resident"] = cache_->resident();
  j["bricks_uploaded"] = stats_.bricks_uploaded;
  j["bytes_streamed"] = streamer_->bytes_streamed();
  j["gpu_bytes_peak"] = tracker_.peak;
  j["budget_bytes"] = settings_.budget;
  j["lod_bias"] = lod_bias_;
  j["device"] = device_.props.deviceName;
  return j.dump(2);
}

}  // namespace sokudo
