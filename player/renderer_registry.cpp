#include "player/renderer_registry.h"

#include <algorithm>
#include <cstdlib>

#include "formats/archive/mesh_view.h"
#include "formats/archive/volume_view.h"
#include "player/mesh_layer.h"
#include "player/residency_sparse.h"
#include "player/volume_layer.h"

namespace sokudo {

namespace {
std::string sparse_unsupported(const vk::Device& d, const SceneNeeds&) {
  if (!d.sparse_enabled) {
    std::string why = SparseResidency::unsupported_reason(d);
    return why.empty() ? std::string("sparse features not enabled on the device") : why;
  }
  return SparseResidency::unsupported_reason(d);
}

std::string stereo_unsupported(const vk::Device& d, const SceneNeeds& n) {
  return n.views > 1 && !d.multiview ? "--stereo: no multiview (VK_KHR_multiview)" : "";
}

std::string mesh_shader_unsupported(const vk::Device& d, const SceneNeeds& n) {
  if (!d.mesh_shader) return "no VK_EXT_mesh_shader with task and mesh shaders";
  if (n.views > 1 && !d.mesh_shader_multiview) return "--stereo: no multiviewMeshShader";
  return stereo_unsupported(d, n);
}

LayerDemand volume_entry_demand(const LayerSource& src, const PlayerSettings& s, uint32_t, bool) {
  return volume_layer_demand(src, s);
}

Result<LayerSource> open_volume(const Archive& a, size_t object, const PlayerSettings& s) {
  auto v = VolumeView::open(a, object);
  if (!v) return v.status();
  if (s.time >= v.value().params().timesteps)
    return error(ErrorCode::kInvalidArgument, "--time " + std::to_string(s.time) + ": the volume has " +
                                                  std::to_string(v.value().params().timesteps) + " time step(s)");
  LayerSource src;
  src.archive = &a, src.object = object, src.volume = std::move(v.value());
  return src;
}

Result<LayerSource> open_mesh(const Archive& a, size_t object, const PlayerSettings&) {
  auto m = MeshView::open(a, object);
  if (!m) return m.status();
  LayerSource src;
  src.archive = &a, src.object = object, src.mesh = std::move(m.value());
  return src;
}
}  // namespace

const std::vector<RendererEntry>& renderer_registry() {
  static const std::vector<RendererEntry> r = [] {
    const RendererKind V = RendererKind::kVolume, M = RendererKind::kMesh;
    std::vector<RendererEntry> v = {
        {"sparse", "sparse", "hardware sparse residency: one sparse 3D image per level, batched page binds", 20,
         sparse_unsupported, V, volume_entry_demand, make_sparse_volume_layer, true},
        {"atlas", "atlas", "portable page table + 3D brick atlas with apron", 10,
         [](const vk::Device&, const SceneNeeds&) { return std::string(); }, V, volume_entry_demand,
         make_atlas_volume_layer},
        {"meshlet-mesh-shader", "page-pool",
         "hardware meshlets: the task shader culls (frustum + normal cone), the mesh shader emits", 20,
         mesh_shader_unsupported, M, mesh_layer_demand, make_mesh_shader_layer, true},
        {"meshlet-compute", "page-pool",
         "portable meshlets: compute frustum + normal-cone cull -> one instanced indirect draw -> vertex pulling", 10,
         stereo_unsupported, M, mesh_layer_demand, make_compute_mesh_layer},
    };
    std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.priority > b.priority; });
    return v;
  }();
  return r;
}

const std::vector<LayerKind>& layer_kinds() {
  static const std::vector<LayerKind> k = {
      {RendererKind::kMesh, sok::ObjectKind::kMesh, "mesh", "meshes", "--mesh", &PlayerSettings::mesh_object, open_mesh,
       mesh_layer_stats_absent},
      {RendererKind::kVolume, sok::ObjectKind::kVolume, "volume", "volumes", "--object", &PlayerSettings::object,
       open_volume, volume_layer_stats_absent},
  };
  return k;
}

namespace {
// Whether the hardware entries rank after the portable ones: on a CPU device, unless
// SOKUDO_HARDWARE_FIRST=1 (the test suites' Mesa 25 copies set it to cover the hardware paths).
bool portable_first(const vk::Device& d) {
  const char* env = std::getenv("SOKUDO_HARDWARE_FIRST");
  return d.props.deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU && !(env && std::string(env) == "1");
}

// The registry in this device's order: by priority, the hardware entries after the portable ones
// where portable_first.
std::vector<const RendererEntry*> ranked(const vk::Device& d) {
  const bool cpu = portable_first(d);
  std::vector<const RendererEntry*> r;
  for (const auto& e : renderer_registry()) r.push_back(&e);
  std::stable_sort(r.begin(), r.end(), [cpu](const RendererEntry* a, const RendererEntry* b) {
    return (cpu && a->hardware) != (cpu && b->hardware) ? !(cpu && a->hardware) : a->priority > b->priority;
  });
  return r;
}

// The name in `forced` ("a" or "a,b") that names a renderer of `kind`, "" if none does; an unknown
// name is returned as it is (choose_renderer reports it).
std::string forced_for(const std::string& forced, RendererKind kind) {
  for (size_t pos = 0; pos <= forced.size();) {
    size_t end = forced.find(',', pos);
    if (end == std::string::npos) end = forced.size();
    const std::string name = forced.substr(pos, end - pos);
    pos = end + 1;
    if (name.empty() || name == "auto") continue;
    const RendererEntry* named = nullptr;
    for (const auto& e : renderer_registry())
      if (e.name == name) named = &e;
    if (!named || named->kind == kind) return name;
  }
  return "";
}
}  // namespace

Result<const RendererEntry*> choose_renderer(const vk::Device& d, const std::string& forced_names, RendererKind kind,
                                             const SceneNeeds& needs) {
  const std::string forced = forced_for(forced_names, kind);
  std::string reasons;
  for (const RendererEntry* e : ranked(d)) {
    if (e->kind != kind) continue;
    if (!forced.empty() && e->name != forced) continue;
    const std::string why = e->unsupported(d, needs);
    if (why.empty()) return e;
    if (!forced.empty())
      return error(ErrorCode::kUnsupported,
                   "renderer '" + forced + "' not supported on " + d.props.deviceName + ": " + why);
    reasons += (reasons.empty() ? "" : "; ") + e->name + ": " + why;
  }
  if (!forced.empty()) {
    std::string names;
    for (const auto& e : renderer_registry()) names += (names.empty() ? "" : ", ") + e.name;
    return error(ErrorCode::kInvalidArgument, "unknown renderer '" + forced + "' (have " + names + ", auto)");
  }
  return error(ErrorCode::kUnsupported,
               std::string("no renderer supported on ") + d.props.deviceName + " (" + reasons + ")");
}

const RendererEntry* next_renderer(const vk::Device& d, const RendererEntry& after, const SceneNeeds& needs) {
  const auto& r = renderer_registry();
  for (auto it = r.begin() + (&after - r.data()) + 1; it != r.end(); ++it)
    if (it->kind == after.kind && it->unsupported(d, needs).empty()) return &*it;
  return nullptr;
}

std::string describe_renderers(const vk::Device& d) {
  std::string out =
      std::string("device: ") + d.props.deviceName + (d.driver.empty() ? "" : ", driver " + d.driver) + "\n";
  const bool cpu = portable_first(d);
  for (const RendererEntry* p : ranked(d)) {
    const RendererEntry& e = *p;
    const std::string why = e.unsupported(d, SceneNeeds{});
    out += e.name + "  priority " + std::to_string(e.priority) +
           (cpu && e.hardware ? " (CPU device: after the portable ones)" : "") +
           "  supported: " + (why.empty() ? std::string("yes") : "no (" + why + ")") + "  - " +
           (e.kind == RendererKind::kMesh ? "meshes: " : "volumes: ") + e.description;
    const std::string stereo = e.unsupported(d, SceneNeeds{2});
    if (why.empty() && !stereo.empty()) {
      const RendererEntry* next = next_renderer(d, e, SceneNeeds{2});
      out += " (" + stereo + ", " + (next ? next->name : std::string("nothing")) + " draws stereo)";
    }
    out += "\n";
  }
  return out;
}

}  // namespace sokudo
