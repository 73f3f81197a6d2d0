#include "player/player_session.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <malloc.h>
#include <thread>

#include "formats/archive/exit_codes.h"
#include "player/budget_plan.h"
#include "player/renderer_registry.h"
#include "player/volume_layer.h"
#include "player/vk_pipeline_cache.h"

namespace sokudo {

namespace {
// The object of `kind` to draw: the named one, else the only one; none (nullopt) when the
// archive holds no object of that kind and none was named.
Result<std::optional<size_t>> pick_object(const Archive& a, const LayerKind& kind, const std::string& name) {
  auto r = a.default_object(uint32_t(kind.object), name);
  if (r) return std::optional<size_t>(r.value());
  if (name.empty() && r.status().code() == ErrorCode::kNotFound) return std::optional<size_t>();
  if (name.empty() && r.status().code() == ErrorCode::kInvalidArgument) {
    std::string names;
    for (size_t i = 0; i < a.object_count(); ++i)
      if (a.object(i).kind == uint32_t(kind.object)) names += (names.empty() ? "" : ", ") + a.object_name(i);
    return error(ErrorCode::kInvalidArgument,
                 a.path() + ": holds several " + kind.plural + " (" + names + "); choose one with " + kind.option);
  }
  return r.status();
}
}  // namespace

int play_exit_code(const Status& s) { return s.code() == ErrorCode::kUnsupported ? kExitNoDevice : kExitInput; }

// A CPU device (lavapipe) bins every frame's triangles into blocks it allocates and frees again;
// glibc hands the freed top of each heap back to the kernel (trim) and faults it in on the next
// frame: 17% of a close-up mesh frame, half its time with the rest of the fault path. Freed
// memory up to 256 MiB per heap is kept instead (peak RSS is unchanged: only memory already
// touched is kept), and blocks below 32 MiB come from the heap rather than fresh mappings.
// The rotation (or reflection) part of a volume's voxel-to-world map: its columns' directions made
// orthonormal in axis order (Gram-Schmidt); a shear is left out, and said. Identity without a map.
static glm::dmat3 volume_rotation(const sok::VolumeParams& p) {
  if (!sok::has_axes(p)) return glm::dmat3(1.0);
  glm::dmat3 a;
  for (int c = 0; c < 3; ++c) a[c] = glm::dvec3(p.axes[c * 3], p.axes[c * 3 + 1], p.axes[c * 3 + 2]);
  glm::dmat3 r;
  r[0] = glm::normalize(a[0]);
  r[1] = glm::normalize(a[1] - r[0] * glm::dot(a[1], r[0]));
  r[2] = glm::normalize(a[2] - r[0] * glm::dot(a[2], r[0]) - r[1] * glm::dot(a[2], r[1]));
  if (glm::determinant(a) < 0 && glm::determinant(r) > 0) r[2] = -r[2];
  double shear = 0;
  for (int c = 0; c < 3; ++c) shear = std::max(shear, glm::length(glm::normalize(a[c]) - r[c]));
  if (shear > 1e-6)
    std::fprintf(stderr, "sokudo-play: the volume's map has a shear (%.3g); drawn with its rotation only\n", shear);
  return r;
}

static void keep_freed_heap() {
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
}

Result<std::unique_ptr<PlayerSession>> PlayerSession::create(const PlayerSettings& s, vk::DeviceOptions dopt,
                                                             Clock::time_point start) {
  std::unique_ptr<PlayerSession> p(new PlayerSession());
  p->settings_ = s;
  p->start_ = start;
  auto ar = Archive::open(s.archive);
  if (!ar) return ar.status();
  p->archive_ = std::move(ar.value());
  if (Status st = p->open_sources(); !st) return st;
  p->setup_scene();
  auto tf = s.lut_file.empty() ? transfer_preset(s.tf) : load_transfer_lut(s.lut_file);
  if (!tf) return tf.status();
  p->tf_ = tf.value();
  // The camera lives in physical units (voxel spacing applied, so anisotropic scans keep their
  // proportions); each frame's rays move to voxel space (ray_setup_in_voxels).
  double extent[3];
  for (int i = 0; i < 3; ++i) extent[i] = 2 * p->scene_.center[i] / p->scene_.map.scale[i];
  auto cam = make_world_camera(s.view, extent, glm::transpose(p->scene_.map.to_frame), s.ortho, s.zoom);
  if (!cam) return cam.status();
  p->camera_ = cam.value();

  // Sparse residency is enabled where the device has it; the registry decides whether to use it.
  dopt.sparse =
      std::any_of(p->sources_.begin(), p->sources_.end(), [](const auto& src) { return src->volume.has_value(); });
  dopt.validation = s.validation;
  if (s.pipeline_cache)
    dopt.pipeline_cache_dir = vk::pipeline_cache_dir(std::getenv("XDG_CACHE_HOME"), std::getenv("HOME"));
  auto dev = vk::create_device(dopt);
  if (!dev) return dev.status();
  p->device_ = dev.value();
  if (p->device_.props.deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU) keep_freed_heap();
  // Leave a core to the frame loop (and, on lavapipe, to the rasteriser threads).
  const int threads = s.threads > 0 ? s.threads : int(std::max(1u, std::thread::hardware_concurrency() - 1));
  if (Status st = p->build_layers(threads); !st) return st;
  for (auto& l : p->layers_)
    if (auto* v = dynamic_cast<VolumeLayer*>(l.get())) p->volume_ = v;
  return p;
}

Status PlayerSession::open_sources() {
  const PlayerSettings& s = settings_;
  // Top layer first (the volume's errors before the mesh's), then put in draw order.
  for (auto it = layer_kinds().rbegin(); it != layer_kinds().rend(); ++it) {
    const LayerKind& k = *it;
    if (!s.only.empty() && s.only != k.noun) continue;
    auto o = pick_object(*archive_, k, s.*k.named);
    if (!o) return o.status();
    if (!o.value()) continue;
    auto src = k.open(*archive_, *o.value(), s);
    if (!src) return src.status();
    sources_.push_back(std::make_unique<LayerSource>(std::move(src.value())));
    kinds_.push_back(&k);
  }
  std::reverse(sources_.begin(), sources_.end());
  std::reverse(kinds_.begin(), kinds_.end());
  if (!sources_.empty()) return Status::ok();
  std::string what;
  for (auto k = layer_kinds().rbegin(); k != layer_kinds().rend(); ++k)  // top layer first: "volume or mesh"
    if (s.only.empty() || s.only == k->noun) what += (what.empty() ? "" : " or ") + std::string(k->noun);
  return error(ErrorCode::kNotFound, s.archive + ": holds no " + what + " object to draw");
}

void PlayerSession::setup_scene() {
  // Scene space: the volume's level-0 voxels, or the mesh's box moved to the origin.
  scene_.views = settings_.stereo ? 2 : 1;
  const LayerSource* vol = nullptr;
  for (const auto& src : sources_)
    if (src->volume && !vol) vol = src.get();
  double dims[3] = {1, 1, 1};
  if (vol) {
    const auto& prm = vol->volume->params();
    for (int i = 0; i < 3; ++i) {
      dims[i] = double(prm.dims[i]);
      scene_.map.offset[i] = prm.origin[i];
      scene_.map.scale[i] = prm.spacing[i] > 0 && std::isfinite(prm.spacing[i]) ? 1.0 / prm.spacing[i] : 1.0;
    }
    scene_.map.to_frame = glm::transpose(volume_rotation(prm));
  } else {
    const auto& mp = sources_.front()->mesh->params();
    for (int i = 0; i < 3; ++i) {
      scene_.map.offset[i] = mp.bounds_min[i];
      scene_.map.scale[i] = 1;
      dims[i] = std::max(mp.bounds_max[i] - mp.bounds_min[i], 1e-6 * std::max(1.0, std::abs(mp.bounds_max[i])));
    }
  }
  scene_.center = glm::dvec3(dims[0], dims[1], dims[2]) * 0.5;
  scene_.radius = glm::length(glm::dvec3(dims[0], dims[1], dims[2])) * 0.5;
  for (const auto& src : sources_) {
    if (!src->mesh) continue;
    // Near and far planes must enclose the mesh as well as the volume.
    const auto& mp = src->mesh->params();
    for (int c = 0; c < 8; ++c) {  // every corner of the box: the map may rotate it
      const glm::dvec3 q(mp.bounds_min[0] + (c & 1 ? mp.bounds_max[0] - mp.bounds_min[0] : 0),
                         mp.bounds_min[1] + (c & 2 ? mp.bounds_max[1] - mp.bounds_min[1] : 0),
                         mp.bounds_min[2] + (c & 4 ? mp.bounds_max[2] - mp.bounds_min[2] : 0));
      scene_.radius = std::max(scene_.radius, glm::length(scene_.map.to_scene(q) - scene_.center));
    }
  }
}

Status PlayerSession::build_layers(int threads) {
  const PlayerSettings& s = settings_;
  const SceneNeeds needs{scene_.views};
  const size_t n = sources_.size();
  std::vector<const RendererEntry*> chosen(n);
  for (size_t i = n; i-- > 0;) {  // top layer first, as the objects were opened
    auto c = choose_renderer(device_, s.renderer, kinds_[i]->kind, needs);
    if (!c) return c.status();
    chosen[i] = c.value();
  }
  // The budget split (player/budget_plan.h): a layer is covered when another is drawn over it.
  const uint64_t readback_bytes = uint64_t(s.width) * scene_.views * s.height * 4;
  std::vector<LayerDemand> demands;
  for (size_t i = 0; i < n; ++i) {
    demands.push_back(chosen[i]->demand(*sources_[i], s, scene_.views, i + 1 < n));
    if (!demands.back().refused.empty()) return error(ErrorCode::kUnsupported, demands.back().refused);
  }
  const BudgetSplit split = split_budget(s.budget, readback_bytes + 65536, demands);
  if (!split.error.empty()) return error(ErrorCode::kInvalidArgument, split.error);
  readback_ = vk::create_host_buffer(device_, tracker_, readback_bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT);
  commands_ = vk::create_commands(device_);
  for (size_t i = 0; i < n; ++i) {
    LayerSetup su;
    su.device = &device_, su.tracker = &tracker_, su.settings = &settings_, su.scene = &scene_;
    su.source = sources_[i].get(), su.tf = &tf_, su.start = start_, su.threads = threads;
    su.store_bytes = split.store[i];
    const LayerPicture below = i ? layers_.back()->picture() : LayerPicture{};
    su.below = i ? &below : nullptr;
    su.covered = i + 1 < n;
    for (const RendererEntry* e = chosen[i]; e;) {
      std::string cannot_hold;
      auto layer = e->create(su, &cannot_hold);
      if (!layer) return layer.status();
      if (layer.value()) {
        layers_.push_back(std::move(layer.value()));
        break;
      }
      const RendererEntry* next = next_renderer(device_, *e, needs);
      if (!next)
        return error(ErrorCode::kUnsupported, e->name + " cannot draw this " + kinds_[i]->noun + ": " + cannot_hold);
      // This object or budget, not the device: the next entry of the kind can still draw it.
      std::fprintf(stderr, "sokudo-play: %s residency cannot hold this %s (%s): using %s\n", e->residency.c_str(),
                   kinds_[i]->noun, cannot_hold.c_str(), next->name.c_str());
      renderer_fallback_ = e->name + ": " + cannot_hold;
      e = next;
    }
  }
  return Status::ok();
}

PlayerSession::~PlayerSession() {
  // Back to front (a layer may hold views of the picture below it); each waits for the device.
  while (!layers_.empty()) layers_.pop_back();
  if (device_.device) {
    vkDeviceWaitIdle(device_.device);
    vk::destroy_buffer(device_, tracker_, readback_);
    vk::destroy_commands(device_, commands_);
    vk::destroy_device(device_);
  }
}

void PlayerSession::set_mode(int m) {
  settings_.mode = m;
  if (volume_) volume_->set_mode(m);
}
int PlayerSession::mode() const { return volume_ ? volume_->mode() : settings_.mode; }
void PlayerSession::set_window(double lo, double hi) {
  if (volume_) volume_->set_window(lo, hi);
}
std::pair<double, double> PlayerSession::window() const { return volume_ ? volume_->window() : std::pair{0.0, 1.0}; }
void PlayerSession::set_skip(bool on) {
  settings_.skip = on;
  if (volume_) volume_->set_skip(on);
}
Status PlayerSession::set_transfer(const std::string& preset) {
  auto tf = transfer_preset(preset);
  if (!tf) return tf.status();
  tf_ = tf.value();
  if (volume_) volume_->set_transfer(tf_);
  return Status::ok();
}
void PlayerSession::set_time(uint32_t t) {
  if (volume_) volume_->set_time(t);
}
uint32_t PlayerSession::time() const { return volume_ ? volume_->time() : settings_.time; }
uint32_t PlayerSession::timesteps() const { return volume_ ? volume_->timesteps() : 1; }

// The sum of a per-layer count over every layer.
template <class T>
T PlayerSession::sum(T (Layer::*count)() const) const {
  T n = 0;
  for (const auto& l : layers_) n += ((*l).*count)();
  return n;
}

uint32_t PlayerSession::resident() const { return sum(&Layer::resident); }
size_t PlayerSession::streaming() const { return sum(&Layer::streaming); }
uint64_t PlayerSession::bytes_streamed() const { return sum(&Layer::bytes_streamed); }
uint64_t PlayerSession::uploaded() const { return sum(&Layer::uploaded); }

void PlayerSession::wait_for_bricks(int ms) {
  for (auto it = layers_.rbegin(); it != layers_.rend(); ++it)  // the volume first, as its bricks dominate
    if ((*it)->streaming()) return (*it)->wait_ready(ms);
}

std::vector<Camera> PlayerSession::eye_cameras() const {
  // The camera is in physical (model) units: the eye moves by model units.
  if (scene_.views == 1) {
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

void PlayerSession::record_copy_to_readback(VkCommandBuffer cmd, const LayerPicture& p, uint32_t eye) {
  VkBufferImageCopy c{};
  c.bufferOffset = VkDeviceSize(eye) * settings_.width * 4;
  c.bufferRowLength = settings_.width * scene_.views;
  c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, p.layer_of_eye0 + eye * p.layer_step, 1};
  c.imageExtent = {settings_.width, settings_.height, 1};
  vkCmdCopyImageToBuffer(cmd, p.image, VK_IMAGE_LAYOUT_GENERAL, readback_.buffer, 1, &c);
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                       nullptr);
}

FrameView PlayerSession::frame_view(uint64_t frame) const {
  FrameView f;
  f.frame = frame;
  f.width = settings_.width, f.height = settings_.height;
  for (const Camera& c : eye_cameras()) f.rays.push_back(ray_setup_in_voxels(c, f.width, f.height, scene_.map.scale));
  return f;
}

void PlayerSession::prefetch(int max_ms) {
  const auto t0 = Clock::now();
  const FrameView f = frame_view(frame_ + 1);  // the view (and LRU clock) of the next frame
  int idle = 0;                                // passes in a row that placed nothing although the workers had time
  for (;;) {
    const uint64_t before = uploaded();
    for (auto& l : layers_) l->stream(f);
    vk::begin(device_, commands_);
    for (auto& l : layers_) l->record_uploads(commands_.cmd);
    if (!warmed_up_)
      for (auto& l : layers_) l->record_warm_up(commands_.cmd, f);
    warmed_up_ = true;
    vk::submit_and_wait(device_, commands_);
    const bool wanting = std::any_of(layers_.begin(), layers_.end(), [](const auto& l) { return l->wants(); });
    if (!wanting || ms_since(t0) > max_ms) return;
    // Nothing placed three times although the workers had time: the budget cannot take more.
    idle = uploaded() == before ? idle + 1 : 0;
    if (idle >= 3) return;
    wait_for_bricks(50);
  }
}

PlayerSession::FrameResult PlayerSession::frame(bool readback, const std::function<void(VkCommandBuffer)>& extra,
                                                VkSemaphore wait, VkSemaphore signal) {
  const auto t0 = Clock::now();
  const FrameView f = frame_view(++frame_);

  for (auto& l : layers_) l->stream(f);
  vk::begin(device_, commands_);
  for (auto& l : layers_) l->record(commands_.cmd, f);
  for (uint32_t eye = 0; eye < scene_.views; ++eye) {
    if (eye > 0) {
      // A ray march has one output image and one set of uniforms: the second eye follows.
      vk::submit_and_wait(device_, commands_);
      vk::begin(device_, commands_);
    }
    for (auto& l : layers_) l->record_eye(commands_.cmd, f, eye);
    if (readback) record_copy_to_readback(commands_.cmd, layers_.back()->picture(), eye);
  }
  if (extra) extra(commands_.cmd);
  vk::submit_and_wait(device_, commands_, wait, VK_PIPELINE_STAGE_TRANSFER_BIT, signal);

  FrameResult r;
  bool all_visible = true;
  for (auto& l : layers_) {
    const LayerFrame lf = l->finish(f);
    r.missing += lf.missing;
    all_visible = all_visible && lf.all_visible;
    r.budget_full = r.budget_full || lf.budget_full;
  }
  // Complete: no ray met a missing brick and every visible brick and mesh page was resident.
  r.complete = r.missing == 0 && all_visible;
  r.ms = ms_since(t0);
  frame_ms_.push_back(r.ms);
  if (r.complete && first_complete_ms_ < 0) first_complete_ms_ = ms_since(start_);
  return r;
}

std::string PlayerSession::stats_json() const {
  auto pct = [&](double q) {
    if (frame_ms_.empty()) return 0.0;
    std::vector<double> v = frame_ms_;
    std::sort(v.begin(), v.end());
    const size_t i = std::min(v.size() - 1, size_t(std::ceil(q * double(v.size()))) - (q > 0 ? 1 : 0));
    return v[i];
  };
  nlohmann::json j;
  j["renderer"] = renderer_name();
  if (!renderer_fallback_.empty()) j["renderer_fallback"] = renderer_fallback_;
  j["residency"] = residency_name();
  j["frames"] = frame_ms_.size();
  j["frame_ms_p50"] = pct(0.5);
  j["frame_ms_p95"] = pct(0.95);
  j["first_complete_frame_ms"] = first_complete_ms_;
  j["bytes_streamed"] = bytes_streamed();
  j["views"] = scene_.views;
  j["gpu_bytes_peak"] = tracker_.peak;
  j["budget_bytes"] = settings_.budget;
  j["lod_bias"] = settings_.lod_bias;  // a volume layer reports the level it settled on
  j["device"] = device_.props.deviceName;
  j["driver"] = device_.driver;
  // Pipeline creation so far and the on-disk cache it went through (player/vk_pipeline_cache.h).
  j["pipeline_cache"] = device_.pipelines.state;
  j["pipeline_cache_loaded_bytes"] = device_.pipelines.loaded_bytes;
  j["pipelines_created"] = device_.pipelines.created;
  j["pipeline_create_ms"] = device_.pipelines.create_ms;
  // Every key in every run: the kinds the scene lacks report zeros.
  for (const LayerKind& k : layer_kinds()) k.stats_absent(j);
  for (const auto& l : layers_) l->stats(j);
  return j.dump(2);
}

}  // namespace sokudo
