// The renderer registry: every way of drawing an archive object is an entry with its kind, its
// hardware requirements, a priority, what it asks of the GPU budget and a factory that builds its
// layer (player/layer.h). Per kind of object, the highest-priority supported entry wins unless
// --renderer names one of that kind (a comma-separated list names one per kind; "auto" none); an
// entry whose factory cannot hold the object (the sparse address space) gives way to the next
// supported entry of its kind. On a CPU device (lavapipe) the hardware entries rank below the
// portable ones (SOKUDO_HARDWARE_FIRST=1 keeps them first): there they stream slower (sparse:
// lavapipe copies into a sparse image texel by texel, ~2x the first frame of the MRI) and draw no
// faster (docs/targets.md, hardware paths). The session builds
// whatever the registry chooses: adding a renderer, a residency backend or a kind of layer is a change here and in its
// own files, never in the frame loop.
//   volumes:
//   sparse               priority 20  sparse-resident 3D images (sparseBinding, sparseResidencyImage3D,
//                                     R16 3D sparse images whose block divides the 64x32x32 brick)
//   atlas                priority 10  page table + 3D brick atlas (any Vulkan 1.1 device)
//   meshes:
//   meshlet-mesh-shader  priority 20  task shader culls, mesh shader emits (VK_EXT_mesh_shader;
//                                     with --stereo also multiviewMeshShader)
//   meshlet-compute      priority 10  compute cull -> one instanced indirect draw -> vertex pulling (any
//                                     Vulkan 1.1 device; --stereo needs multiview)
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <memory>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/status.h"
#include "player/layer.h"
#include "player/vk_device.h"

namespace sokudo {

enum class RendererKind { kVolume, kMesh };

// What the scene asks of every renderer beyond its kind.
struct SceneNeeds {
  uint32_t views = 1;  // 2 with --stereo
};

struct RendererEntry {
  std::string name, residency, description;
  int priority = 0;
  // "" when the device can run it for this scene, else why not.
  std::string (*unsupported)(const vk::Device& d, const SceneNeeds& n);
  RendererKind kind = RendererKind::kVolume;
  // What its layer asks of the budget (covered: another layer is drawn over it).
  LayerDemand (*demand)(const LayerSource& src, const PlayerSettings& s, uint32_t views, bool covered);
  // Builds its layer; nullptr with *cannot_hold set when it cannot hold this object or budget.
  Result<std::unique_ptr<Layer>> (*create)(const LayerSetup& setup, std::string* cannot_hold);
  bool hardware = false;  // sparse residency, mesh shaders: ranked below the portable entries on a CPU device
};

// The kinds of layer, in draw order (each draws over the one before): what archive objects they
// draw, the option that names one, and their --stats keys for a scene without them.
struct LayerKind {
  RendererKind kind;
  sok::ObjectKind object;
  const char* noun;                    // "volume", "mesh" (--only takes it)
  const char* plural;                  // "volumes", "meshes"
  const char* option;                  // "--object", "--mesh"
  std::string PlayerSettings::*named;  // the settings field that option fills
  // Opens its source (views, checks against the settings).
  Result<LayerSource> (*open)(const Archive& a, size_t object, const PlayerSettings& s);
  void (*stats_absent)(nlohmann::json& j);
};

const std::vector<RendererEntry>& renderer_registry();
const std::vector<LayerKind>& layer_kinds();
// The renderer for objects of `kind`: forced ("a" or "a,b", one name per kind) empty, "auto" or
// naming no renderer of this kind: the best supported; else that one (an error naming why when
// unsupported). An unknown name is an error.
Result<const RendererEntry*> choose_renderer(const vk::Device& d, const std::string& forced, RendererKind kind,
                                             const SceneNeeds& needs = {});
// The next supported entry of the same kind after `e` in priority order (a hardware entry's
// fallback is the portable one on every device), or nullptr.
const RendererEntry* next_renderer(const vk::Device& d, const RendererEntry& e, const SceneNeeds& needs);
// One line per renderer, in this device's order: name, priority, supported yes/no and why.
std::string describe_renderers(const vk::Device& d);

}  // namespace sokudo
