#include "player/renderer_registry.h"

#include <algorithm>

#include "player/residency_sparse.h"

namespace sokudo {

const std::vector<RendererEntry>& renderer_registry() {
  static const std::vector<RendererEntry> r = [] {
    std::vector<RendererEntry> v = {
        {"sparse", "sparse", "hardware sparse residency: one sparse 3D image per level, batched page binds", 20,
         [](const vk::Device& d) {
           if (!d.sparse_enabled) {
             std::string why = SparseResidency::unsupported_reason(d);
             return why.empty() ? std::string("sparse features not enabled on the device") : why;
           }
           return SparseResidency::unsupported_reason(d);
         }},
        {"atlas", "atlas", "portable page table + 3D brick atlas with apron", 10,
         [](const vk::Device&) { return std::string(); }},
        {"meshlet-mesh-shader", "page-pool",
         "hardware meshlets: the task shader culls (frustum + normal cone), the mesh shader emits", 20,
         [](const vk::Device& d) {
           return d.mesh_shader ? std::string() : std::string("no VK_EXT_mesh_shader with task and mesh shaders");
         },
         RendererKind::kMesh},
        {"meshlet-compute", "page-pool",
         "portable meshlets: compute frustum + normal-cone cull -> one instanced indirect draw -> vertex pulling", 10,
         [](const vk::Device&) { return std::string(); }, RendererKind::kMesh},
    };
    std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.priority > b.priority; });
    return v;
  }();
  return r;
}

Result<const RendererEntry*> choose_renderer(const vk::Device& d, const std::string& forced_name, RendererKind kind) {
  std::string forced = forced_name;
  if (!forced.empty()) {
    const RendererEntry* named = nullptr;
    for (const auto& e : renderer_registry())
      if (e.name == forced) named = &e;
    if (named && named->kind != kind) forced.clear();  // it picks the other kind's renderer
  }
  for (const auto& e : renderer_registry()) {
    if (e.kind != kind) continue;
    if (!forced.empty() && e.name != forced) continue;
    const std::string why = e.unsupported(d);
    if (why.empty()) return &e;
    if (!forced.empty())
      return error(ErrorCode::kUnsupported, "renderer '" + forced + "' not supported on " + d.props.deviceName + ": " + why);
  }
  if (!forced.empty()) {
    std::string names;
    for (const auto& e : renderer_registry()) names += (names.empty() ? "" : ", ") + e.name;
    return error(ErrorCode::kInvalidArgument, "unknown renderer '" + forced + "' (have " + names + ")");
  }
  return error(ErrorCode::kUnsupported, std::string("no renderer supported on ") + d.props.deviceName);
}

std::string describe_renderers(const vk::Device& d) {
  std::string out = std::string("device: ") + d.props.deviceName + (d.driver.empty() ? "" : ", driver " + d.driver) + "\n";
  for (const auto& e : renderer_registry()) {
    const std::string why = e.unsupported(d);
    out += e.name + "  priority " + std::to_string(e.priority) + "  supported: " +
           (why.empty() ? std::string("yes") : "no (" + why + ")") + "  - " +
           (e.kind == RendererKind::kMesh ? "meshes: " : "volumes: ") + e.description;
    if (e.name == "meshlet-mesh-shader" && why.empty() && !d.mesh_shader_multiview)
      out += " (--stereo: no multiviewMeshShader, meshlet-compute draws stereo)";
    out += "\n";
  }
  return out;
}

}  // namespace sokudo
