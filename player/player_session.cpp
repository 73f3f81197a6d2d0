#include "player/player_session.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

#include "player/budget_plan.h"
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

namespace {
// The object of `kind` to draw: the named one, else the only one; none (nullopt) when the
// archive holds no object of that kind and none was named.
Result<std::optional<size_t>> pick_object(const Archive& a, sok::ObjectKind kind, const std::string& name,
                                          const char* option) {
  auto r = a.default_object(uint32_t(kind), name);
  if (r) return std::optional<size_t>(r.value());
  if (name.empty() && r.status().code() == ErrorCode::kNotFound) return std::optional<size_t>();
  if (name.empty() && r.status().code() == ErrorCode::kInvalidArgument) {
    std::string names;
    for (size_t i = 0; i < a.object_count(); ++i)
      if (a.object(i).kind == uint32_t(kind)) names += (names.empty() ? "" : ", ") + a.object_name(i);
    return error(ErrorCode::kInvalidArgument, a.path() + ": holds several " +
                                                  (kind == sok::ObjectKind::kMesh ? "meshes" : "volumes") + " (" +
                                                  names + "); choose one with " + option);
  }
  return r.status();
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
  std::optional<size_t> vol_obj, mesh_obj;
  if (s.only != "mesh") {
    auto o = pick_object(*p->archive_, sok::ObjectKind::kVolume, s.object, "--object");
    if (!o) return o.status();
    vol_obj = o.value();
  }
  if (s.only != "volume") {
    auto o = pick_object(*p->archive_, sok::ObjectKind::kMesh, s.mesh_object, "--mesh");
    if (!o) return o.status();
    mesh_obj = o.value();
  }
  if (!vol_obj && !mesh_obj)
    return error(ErrorCode::kNotFound,
                 s.archive + ": holds no " +
                     (s.only == "volume" ? "volume" : s.only == "mesh" ? "mesh" : "volume or mesh") + " object to draw");
  if (vol_obj) {
    auto vv = VolumeView::open(*p->archive_, *vol_obj);
    if (!vv) return vv.status();
    p->view_ = std::move(vv.value());
  }
  if (mesh_obj) {
    auto mv = MeshView::open(*p->archive_, *mesh_obj);
    if (!mv) return mv.status();
    p->mesh_ = std::move(mv.value());
  }
  p->views_ = s.stereo ? 2 : 1;

  // Scene space: the volume's level-0 voxels, or the mesh's box moved to the origin.
  double dims[3] = {1, 1, 1};
  if (p->view_) {
    const auto& prm = p->view_->params();
    if (s.time >= prm.timesteps)
      return error(ErrorCode::kInvalidArgument, "--time " + std::to_string(s.time) + ": the volume has " +
                                                    std::to_string(prm.timesteps) + " time step(s)");
    for (int i = 0; i < 3; ++i) {
      dims[i] = double(prm.dims[i]);
      p->map_.offset[i] = prm.origin[i];
      p->map_.scale[i] = prm.spacing[i] > 0 && std::isfinite(prm.spacing[i]) ? 1.0 / prm.spacing[i] : 1.0;
    }
  } else {
    const auto& mp = p->mesh_->params();
    for (int i = 0; i < 3; ++i) {
      p->map_.offset[i] = mp.bounds_min[i];
      p->map_.scale[i] = 1;
      dims[i] = std::max(mp.bounds_max[i] - mp.bounds_min[i], 1e-6 * std::max(1.0, std::abs(mp.bounds_max[i])));
    }
  }
  p->scene_center_ = glm::dvec3(dims[0], dims[1], dims[2]) * 0.5;
  p->scene_radius_ = glm::length(glm::dvec3(dims[0], dims[1], dims[2])) * 0.5;
  if (p->mesh_) {
    // Near and far planes must enclose the mesh as well as the volume.
    const auto& mp = p->mesh_->params();
    const glm::dvec3 lo = p->map_.to_scene(glm::dvec3(mp.bounds_min[0], mp.bounds_min[1], mp.bounds_min[2]));
    const glm::dvec3 hi = p->map_.to_scene(glm::dvec3(mp.bounds_max[0], mp.bounds_max[1], mp.bounds_max[2]));
    p->scene_radius_ = std::max(p->scene_radius_, glm::length(glm::max(glm::abs(lo - p->scene_center_),
                                                                       glm::abs(hi - p->scene_center_))));
  }
  p->time_ = s.time;
  p->mode_ = s.mode;
  p->lod_bias_ = s.lod_bias;
  if (p->view_) {
    const auto& prm = p->view_->params();
    p->range_ = value_range_of(*p->view_);
    p->lo_ = s.window ? s.window->first : prm.value_min;
    p->hi_ = s.window ? s.window->second : prm.value_max;
    if (!(p->hi_ > p->lo_)) p->hi_ = p->lo_ + 1;
  }
  if (!s.lut_file.empty()) {
    auto tf = load_transfer_lut(s.lut_file);
    if (!tf) return tf.status();
    p->tf_ = tf.value();
  } else {
    auto tf = transfer_preset(s.tf);
    if (!tf) return tf.status();
    p->tf_ = tf.value();
  }
  // The camera lives in physical units (voxel spacing applied, so anisotropic scans keep their
  // proportions); each frame's rays move to voxel space (ray_setup_in_voxels).
  const double extent[3] = {dims[0] / p->map_.scale[0], dims[1] / p->map_.scale[1], dims[2] / p->map_.scale[2]};
  auto cam = make_camera(s.view, extent, s.ortho, s.zoom);
  if (!cam) return cam.status();
  p->camera_ = cam.value();

  dopt.sparse = p->view_.has_value();  // enabled where the device has it; the registry decides whether to use it
  dopt.validation = s.validation;
  auto dev = vk::create_device(dopt);
  if (!dev) return dev.status();
  p->device_ = dev.value();
  if (p->view_) {
    auto choice = choose_renderer(p->device_, s.renderer, RendererKind::kVolume);
    if (!choice) return choice.status();
    p->renderer_name_ = choice.value()->name;
  }
  if (p->mesh_) {
    auto choice = choose_renderer(p->device_, s.renderer, RendererKind::kMesh);
    if (!choice) return choice.status();
    p->mesh_renderer_name_ = choice.value()->name;
    if (p->mesh_renderer_name_ == "meshlet-mesh-shader" && p->views_ > 1 && !p->device_.mesh_shader_multiview) {
      if (s.renderer == p->mesh_renderer_name_)
        return error(ErrorCode::kUnsupported, "--renderer meshlet-mesh-shader --stereo: " +
                                                  std::string(p->device_.props.deviceName) + " has no multiviewMeshShader");
      p->mesh_renderer_name_ = "meshlet-compute";
    }
    if (p->renderer_name_.empty()) p->renderer_name_ = p->mesh_renderer_name_;
    if (p->views_ > 1 && !p->device_.multiview)
      return error(ErrorCode::kUnsupported, std::string("--stereo: ") + p->device_.props.deviceName +
                                                " has no multiview (VK_KHR_multiview)");
  }

  // The budget split (player/budget_plan.h).
  const uint32_t W = s.width, H = s.height;
  const uint64_t slot = AtlasResidency::slot_bytes();
  uint32_t entries = 0;
  BudgetInputs bi;
  bi.budget = s.budget;
  bi.readback = uint64_t(W) * p->views_ * H * 4 + 65536;
  if (p->view_) {
    entries = p->table(p->time_).entries();
    bi.volume_slot = slot;
    bi.volume_fixed = VolumeRenderer::fixed_bytes(entries, W, H);
  }
  if (p->mesh_) {
    bi.page_slot = MeshRenderer::slot_bytes(*p->mesh_);
    bi.mesh_fixed = MeshRenderer::fixed_bytes(*p->mesh_, W, H, p->views_, p->view_.has_value());
    bi.mesh_pages = p->mesh_->pages().size();
  }
  const BudgetPlan plan = plan_budget(bi);
  if (!plan.error.empty()) return error(ErrorCode::kInvalidArgument, plan.error);
  p->staging_slots_ = plan.staging_slots;
  const uint64_t readback_bytes = bi.readback;
  p->readback_ = vk::create_host_buffer(p->device_, p->tracker_, readback_bytes - 65536, VK_BUFFER_USAGE_TRANSFER_DST_BIT);
  p->commands_ = vk::create_commands(p->device_);
  // Leave a core to the frame loop (and, on lavapipe, to the rasteriser threads).
  const int threads = s.threads > 0 ? s.threads : int(std::max(1u, std::thread::hardware_concurrency() - 1));

  if (p->mesh_) {
    MeshRenderer::Config c;
    c.width = W, c.height = H, c.views = p->views_, c.cull = s.cull, c.pool_bytes = plan.pool_bytes;
    c.position_target = p->view_.has_value();
    c.mesh_shader = p->mesh_renderer_name_ == "meshlet-mesh-shader";
    p->mesh_renderer_ = std::make_unique<MeshRenderer>(p->device_, p->tracker_, *p->mesh_, p->map_, c);
    p->page_cache_ = std::make_unique<BrickCache>(p->mesh_renderer_->capacity());
    p->page_streamer_ = std::make_unique<MeshPageStreamer>(*p->mesh_, threads);
    p->page_failed_.assign(p->mesh_->pages().size(), 0);
  }
  if (p->view_) {
    const auto& prm = p->view_->params();
    const BrickTable& tab = p->table(p->time_);
    uint64_t max_bricks = 0;
    for (uint32_t e = 0; e < entries; ++e) max_bricks += !tab.info(e).uniform;
    max_bricks = std::max<uint64_t>(max_bricks * prm.timesteps, 1);
    const uint64_t store = plan.store_bytes;
    if (p->renderer_name_ == "sparse") {
      std::vector<std::array<uint32_t, 3>> grids;
      for (const auto& L : tab.levels()) grids.push_back({L.grid[0], L.grid[1], L.grid[2]});
      std::string why;
      auto* r = SparseResidency::create(p->device_, p->tracker_, grids, store, &why);
      if (r) {
        p->residency_.reset(r);
      } else {  // this volume or budget, not the device: the portable path can still draw it
        std::fprintf(stderr, "sokudo-play: sparse residency cannot hold this volume (%s): using atlas\n", why.c_str());
        p->renderer_fallback_ = "sparse: " + why;
        p->renderer_name_ = "atlas";
      }
    }
    if (!p->residency_) {
      auto* r = AtlasResidency::create(p->device_, p->tracker_, store, max_bricks);
      if (!r) return error(ErrorCode::kInvalidArgument, "--budget too small for the brick atlas");
      p->residency_.reset(r);
    }
    p->cache_ = std::make_unique<BrickCache>(p->residency_->capacity());
    VkImageView mc = p->mesh_renderer_ ? p->mesh_renderer_->color().view : VK_NULL_HANDLE;
    VkImageView mpos = p->mesh_renderer_ ? p->mesh_renderer_->position().view : VK_NULL_HANDLE;
    p->renderer_ = std::make_unique<VolumeRenderer>(p->device_, p->tracker_, *p->residency_,
                                                    p->renderer_name_ == "sparse", entries, W, H, mc, mpos);
    p->renderer_->set_transfer_function(p->tf_);
    p->staging_ = vk::create_host_buffer(p->device_, p->tracker_, p->staging_slots_ * slot, VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
    p->streamer_ = std::make_unique<BrickStreamer>(*p->view_, p->range_, threads);
    p->slot_of_.assign(entries, -1);
    p->failed_.assign(entries, 0);
  }
  return p;
}

PlayerSession::~PlayerSession() {
  streamer_.reset();
  page_streamer_.reset();
  if (device_.device) {
    vkDeviceWaitIdle(device_.device);
    renderer_.reset();
    residency_.reset();
    mesh_renderer_.reset();
    vk::destroy_buffer(device_, tracker_, staging_);
    vk::destroy_buffer(device_, tracker_, readback_);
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
  if (renderer_) renderer_->set_transfer_function(tf_);
  skip_dirty_ = true;
  return Status::ok();
}

void PlayerSession::set_time(uint32_t t) {
  if (!view_ || t >= view_->timesteps() || t == time_) return;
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
  // MIP's per-ray test: the largest value a sample inside the brick can take.
  const BrickTable& tab = table(time_);
  uint32_t* mx = renderer_->brick_max();
  for (uint32_t e = 0; e < tab.entries(); ++e) mx[e] = settings_.skip ? range_.to_unorm(tab.info(e).dmax) : 0xffffu;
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
    } else if (inf.uniform || failed_[e] == kUnreadable) {
      const double val = failed_[e] ? view_->params().empty_fill : inf.value;
      v = SOKUDO_PT_CONSTANT | (uint32_t(range_.to_unorm(val)) << SOKUDO_PT_VALUE_SHIFT);
    } else if (failed_[e] == kNoMemory) {
      v = SOKUDO_PT_COARSER;
    } else {
      v = SOKUDO_PT_MISSING;
    }
    if (skip_[e]) v |= SOKUDO_PT_SKIP;
    pt[e] = v;
  }
}

std::vector<Camera> PlayerSession::eye_cameras() const {
  // The camera is in physical (model) units: the eye moves by model units.
  if (views_ == 1) {
    Camera c = camera_;
    if (settings_.eye_offset != 0) pan(c, settings_.eye_offset, 0);
    return {c};
  }
  const double ipd = settings_.ipd >= 0 ? settings_.ipd : camera_.radius / 20;
  Camera l = camera_, r = camera_;
  pan(l, -0.5 * ipd, 0);
  pan(r, 0.5 * ipd, 0);
  return {l, r};
}

std::vector<uint32_t> PlayerSession::stream_bricks(const std::vector<RaySetup>& rays, ViewQuery& q) {
  if (skip_dirty_) refresh_skip();
  const BrickTable& tab = table(time_);
  const int nl = int(tab.levels().size());
  const uint32_t W = settings_.width, H = settings_.height;
  slots_exhausted_ = false;
  // Visibility, coarsening the LOD while the working set does not fit the residency.
  q.rays = rays[0];
  q.width = W, q.height = H;
  if (settings_.clip)
    for (int i = 0; i < 3; ++i) q.clip_lo[i] = (*settings_.clip)[size_t(i)], q.clip_hi[i] = (*settings_.clip)[size_t(i) + 3];
  const uint32_t cap = cache_->capacity();
  q.lod_bias = lod_bias_;
  const bool contiguous = residency_->contiguous();
  auto needs_slot = [&](uint32_t e) { return contiguous ? !tab.info(e).uniform2 : !tab.info(e).uniform; };
  // Every eye's bricks, each entry once. A contiguous residency (sparse) filters near a face
  // from the neighbour's texels in the same image, so those neighbours are part of the working
  // set too: counting them here lets the LOD coarsen until they fit as well.
  size_t visible = 0;  // of the last selection, neighbours not counted
  auto select = [&](const ViewQuery& vq) {
    std::vector<uint32_t> all;
    std::vector<uint8_t> seen(tab.entries(), 0);
    for (const auto& r : rays) {
      ViewQuery e = vq;
      e.rays = r;
      for (uint32_t i : select_visible(tab, skip_, e))
        if (!seen[i]) seen[i] = 1, all.push_back(i);
    }
    visible = all.size();
    if (contiguous) {
      const std::vector<uint32_t> in_view = all;
      for (const auto& r : rays) {
        ViewQuery e = vq;
        e.rays = r;
        for (uint32_t i : filter_support(tab, in_view, e))
          if (!seen[i]) seen[i] = 1, all.push_back(i);
      }
    }
    return all;
  };
  // Headroom (90% to coarsen, 85% to refine) only matters when the store cannot hold every brick
  // of the time step that needs a slot; when it can, the view's own level is always used.
  const bool everything_fits = cap >= tab.slot_bricks(residency_->contiguous());
  const uint64_t coarsen_above = everything_fits ? UINT64_MAX : cap * 9ull / 10;
  const uint64_t refine_within = everything_fits ? UINT64_MAX : cap * 85ull / 100;
  std::vector<uint32_t> needed = select(q);
  while (needed.size() > coarsen_above && q.lod_bias < nl - 1) {
    q.lod_bias += 1;
    needed = select(q);
  }
  while (q.lod_bias > settings_.lod_bias && (q.lod_bias == lod_bias_ || everything_fits)) {
    ViewQuery finer = q;
    finer.lod_bias = std::max(settings_.lod_bias, q.lod_bias - 1);
    const size_t coarser_visible = visible;
    auto f = select(finer);
    if (f.size() > refine_within) {
      visible = coarser_visible;
      break;
    }
    q = finer, needed = std::move(f);
    if (!everything_fits) break;  // one level per frame under pressure
  }
  lod_bias_ = q.lod_bias;
  stats_.bricks_visible = visible;

  // Ray-reported misses of the last frame come after the visible set.
  std::vector<BrickKey> wanted;
  std::vector<uint8_t> listed(tab.entries(), 0);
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
      if (b.key.t == time_) failed_[e] = kUnreadable;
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
    if (!a) {  // everything resident is in use this frame
      // At the coarsest level nothing can make room: the view needs more than the budget holds.
      if (lod_bias_ >= nl - 1) slots_exhausted_ = true;
      continue;
    }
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
    if (!residency_->place(sb)) {  // no memory for it (logged by the backend): drawn from coarser levels
      drop_unplaced({b.key});
      continue;
    }
    if (current) slot_of_[e] = int32_t(a->slot);
    ++staged;
    ++stats_.bricks_uploaded;
    if (!ever_uploaded_.insert(b.key).second) ++stats_.bricks_reuploaded;
  }
  // Prefetch the next time step's bricks for this view once the current one is satisfied.
  if (wanted.empty() && view_->timesteps() > 1 && residency_->multi_time()) {
    const uint32_t tn = (time_ + 1) % view_->timesteps();
    const BrickTable& nt = table(tn);
    for (uint32_t e : needed)
      if (!nt.info(e).uniform && !failed_[e] && !cache_->find(nt.key(e))) wanted.push_back(nt.key(e));
  }
  if (!wanted.empty() && stats_.first_request_ms < 0) stats_.first_request_ms = ms_since(start_);
  streamer_->want(wanted);

  write_page_table();
  return needed;
}

void PlayerSession::drop_unplaced(const std::vector<BrickKey>& keys) {
  // Not retried this session (like an unreadable brick): the frame completes from the coarser
  // levels the rays fall back to.
  for (const BrickKey& k : keys) {
    cache_->evict_if([&](const BrickKey& c) { return c == k; });
    if (k.t != time_) continue;
    const uint32_t e = table(k.t).levels()[k.level].first + uint32_t(k.index);
    slot_of_[e] = -1;
    failed_[e] = kNoMemory;
  }
}

std::vector<uint32_t> PlayerSession::stream_pages(const std::vector<MeshViewSetup>& views) {
  std::vector<uint32_t> needed = select_pages(mesh_->pages(), map_, views);
  stats_.pages_visible = needed.size();
  std::vector<uint32_t> wanted;
  for (uint32_t pg : needed) {
    if (page_failed_[pg]) continue;
    if (auto slot = page_cache_->find(BrickKey{0, 0, pg})) page_cache_->touch(*slot, frame_);
    else wanted.push_back(pg);
  }
  for (auto& [slot, k] : page_cache_->evict_unseen(frame_, settings_.evict_after)) mesh_renderer_->evict(uint32_t(k.index));
  // Take what the workers finished: a slot each (the least recently seen page not needed by
  // this frame gives its slot up), copied into the pool.
  for (auto& pg : page_streamer_->take(64)) {
    if (pg.failed) {
      page_failed_[pg.page] = 1;
      if (logged_page_failures_.insert(pg.page).second)
        std::fprintf(stderr, "sokudo-play: mesh page #%u unreadable, not drawn: %s\n", pg.page, pg.error.c_str());
      continue;
    }
    const BrickKey key{0, 0, pg.page};
    if (page_cache_->find(key)) continue;
    auto a = page_cache_->allocate(key, frame_, frame_);
    if (!a) continue;  // every slot holds a page this frame draws: over budget, keep what is there
    if (a->evicted) mesh_renderer_->evict(uint32_t(a->evicted->index));
    mesh_renderer_->place(pg.page, a->slot, pg.bytes);
    ++stats_.pages_uploaded;
    if (!ever_uploaded_pages_.insert(pg.page).second) ++stats_.pages_reuploaded;
  }
  page_streamer_->want(wanted);
  return needed;
}

void PlayerSession::record_copy_to_readback(VkCommandBuffer cmd, VkImage image, uint32_t layer, uint32_t eye) {
  VkBufferImageCopy c{};
  c.bufferOffset = VkDeviceSize(eye) * settings_.width * 4;
  c.bufferRowLength = settings_.width * views_;
  c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, layer, 1};
  c.imageExtent = {settings_.width, settings_.height, 1};
  vkCmdCopyImageToBuffer(cmd, image, VK_IMAGE_LAYOUT_GENERAL, readback_.buffer, 1, &c);
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                       nullptr);
}

VkImage PlayerSession::output_image() const {
  return renderer_ ? renderer_->output_image() : mesh_renderer_->color().image;
}

void PlayerSession::wait_for_bricks(int ms) {
  if (streamer_ && streamer_->busy()) streamer_->wait_ready(ms);
  else if (page_streamer_ && page_streamer_->busy()) page_streamer_->wait_ready(ms);
}

PlayerSession::FrameResult PlayerSession::frame(bool readback, const std::function<void(VkCommandBuffer)>& extra,
                                               VkSemaphore wait, VkSemaphore signal) {
  const auto t0 = Clock::now();
  ++frame_;
  const uint32_t W = settings_.width, H = settings_.height;
  std::vector<RaySetup> rays;
  for (const Camera& c : eye_cameras()) rays.push_back(ray_setup_in_voxels(c, W, H, map_.scale));

  ViewQuery q;
  std::vector<uint32_t> needed, pages_needed;
  if (view_) needed = stream_bricks(rays, q);
  std::vector<MeshViewSetup> mesh_views;
  if (mesh_) {
    for (const auto& r : rays) mesh_views.push_back(mesh_view(r, W, H, scene_center_, scene_radius_));
    pages_needed = stream_pages(mesh_views);
  }

  FrameUniforms u;
  if (view_) {
    renderer_->clear_feedback();
    if (auto unbound = residency_->flush_binds(); !unbound.empty()) {
      drop_unplaced(unbound);
      write_page_table();
    }
    const BrickTable& tab = table(time_);
    const int nl = int(tab.levels().size());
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
  }
  vk::begin(device_, commands_);
  if (view_) residency_->record_uploads(commands_.cmd, staging_.buffer);
  if (mesh_) mesh_renderer_->record(commands_.cmd, mesh_views);
  for (uint32_t eye = 0; eye < views_; ++eye) {
    if (eye > 0) {
      // The ray march has one output image and one set of uniforms: the second eye follows.
      vk::submit_and_wait(device_, commands_);
      vk::begin(device_, commands_);
    }
    if (view_) {
      renderer_->record(commands_.cmd, mode_, rays[eye], u, mesh_ ? int(eye) : -1);
      if (readback) record_copy_to_readback(commands_.cmd, renderer_->output_image(), 0, eye);
    } else if (readback) {
      record_copy_to_readback(commands_.cmd, mesh_renderer_->color().image, eye, eye);
    }
  }
  if (extra) extra(commands_.cmd);
  vk::submit_and_wait(device_, commands_, wait, VK_PIPELINE_STAGE_TRANSFER_BIT, signal);

  FrameResult r;
  bool all_visible = true;
  if (view_) {
    const BrickTable& tab = table(time_);
    const uint32_t* fb = renderer_->feedback();
    r.missing = fb[0];
    requested_.clear();
    if (r.missing)
      for (uint32_t e = 0; e < tab.entries(); ++e)
        if (fb[1 + e]) requested_.push_back(e);
    for (uint32_t e : needed)
      if (slot_of_[e] < 0 && !failed_[e]) all_visible = false;
  }
  if (mesh_) {
    const auto c = mesh_renderer_->counters();
    stats_.meshlets_drawn = c.meshlets_drawn;
    stats_.triangles_drawn = c.triangles_drawn;
    uint32_t resident = 0, missing = 0;
    for (uint32_t pg : pages_needed) {
      if (page_failed_[pg]) continue;
      if (mesh_renderer_->resident(pg)) ++resident;
      else ++missing;
    }
    r.missing += missing;
    if (missing) all_visible = false;
    // Every page slot holds a page this view draws and more are needed: the budget is full.
    if (missing > 0 && resident >= mesh_renderer_->capacity()) r.budget_full = true;
  }
  if (view_ && slots_exhausted_) r.budget_full = true;
  // Complete: no ray met a missing brick and every visible brick and mesh page was resident.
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
  if (!renderer_fallback_.empty()) j["renderer_fallback"] = renderer_fallback_;
  j["residency"] = residency_name();
  j["frames"] = stats_.frame_ms.size();
  j["frame_ms_p50"] = pct(0.5);
  j["frame_ms_p95"] = pct(0.95);
  j["first_complete_frame_ms"] = stats_.first_complete_ms;
  j["first_request_ms"] = stats_.first_request_ms;
  j["bricks_visible"] = stats_.bricks_visible;
  j["bricks_resident"] = cache_ ? cache_->resident() : 0;
  j["bricks_uploaded"] = stats_.bricks_uploaded;
  j["bricks_reuploaded"] = stats_.bricks_reuploaded;
  // Bricks (of every level) whose every sample is known not to contribute under the current mode
  // and transfer function: what empty-space skipping leaps over (0 with --no-skip).
  j["bricks_skippable"] = uint64_t(std::count(skip_.begin(), skip_.end(), uint8_t(1)));
  j["bytes_streamed"] = bytes_streamed();
  j["meshlets_total"] = mesh_ ? mesh_->meshlets().size() : 0;
  j["meshlets_drawn"] = stats_.meshlets_drawn;
  j["triangles_drawn"] = stats_.triangles_drawn;
  if (mesh_) {
    j["mesh_renderer"] = mesh_renderer_name_;
    j["triangles_total"] = mesh_->params().triangle_count;
    j["pages_total"] = mesh_->pages().size();
    j["pages_visible"] = stats_.pages_visible;
    j["pages_resident"] = page_cache_->resident();
    j["pages_uploaded"] = stats_.pages_uploaded;
    j["pages_reuploaded"] = stats_.pages_reuploaded;
    j["page_slot_bytes"] = MeshRenderer::slot_bytes(*mesh_);
    j["pages_capacity"] = mesh_renderer_->capacity();
  }
  j["views"] = views_;
  j["gpu_bytes_peak"] = tracker_.peak;
  j["budget_bytes"] = settings_.budget;
  j["lod_bias"] = lod_bias_;
  j["device"] = device_.props.deviceName;
  j["driver"] = device_.driver;
  return j.dump(2);
}

}  // namespace sokudo
