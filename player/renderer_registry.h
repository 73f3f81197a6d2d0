// The renderer registry: every residency backend / renderer declares its hardware requirements
// and a priority; per kind of object, the highest-priority supported one wins unless --renderer
// names one of that kind.
//   volumes:
//   sparse           priority 20  sparse-resident 3D images (sparseBinding, sparseResidencyImage3D,
//                                 R16 3D sparse images whose block divides the 64x32x32 brick)
//   atlas            priority 10  page table + 3D brick atlas (any Vulkan 1.1 device)
//   meshes:
//   meshlet-mesh-shader  priority 20  task shader culls, mesh shader emits (VK_EXT_mesh_shader;
//                                 with --stereo also multiviewMeshShader, else the session falls back)
//   meshlet-compute  priority 10  compute cull -> one instanced indirect draw -> vertex pulling (any
//                                 Vulkan 1.1 device)
#pragma once

#include <string>
#include <vector>

#include "formats/archive/status.h"
#include "player/vk_device.h"

namespace sokudo {

enum class RendererKind { kVolume, kMesh };

struct RendererEntry {
  std::string name, residency, description;
  int priority = 0;
  // "" when the device can run it, else why not.
  std::string (*unsupported)(const vk::Device& d);
  RendererKind kind = RendererKind::kVolume;
};

const std::vector<RendererEntry>& renderer_registry();
// The renderer for objects of `kind`: forced empty or naming a renderer of another kind: the best
// supported; else that one (an error naming why when unsupported). An unknown name is an error.
Result<const RendererEntry*> choose_renderer(const vk::Device& d, const std::string& forced, RendererKind kind);
// One line per renderer: name, priority, supported yes/no and why.
std::string describe_renderers(const vk::Device& d);

}  // namespace sokudo
