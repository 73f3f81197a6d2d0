// Meshlet visibility, CPU side: the scene-space camera matrices the draw pass uses (derived from
// the same RaySetup as the ray marcher, so a mesh and a volume line up pixel for pixel), frustum
// planes, the per-meshlet test the cull shader runs (meshlet_visible in
// shaders/meshlet_common.glsl), and the choice of pages to stream.
//
// Scene space: the ray marcher's level-0 voxel space. A mesh's model coordinates p map to it by
// scene = (to_frame (p - offset)) * scale (per axis): offset = the volume's origin, to_frame the
// inverse of its rotation in world (identity for an axis-aligned volume) and scale = 1 / spacing
// in a mixed scene; offset = the mesh's bounds minimum, to_frame and scale identity without a volume.
#pragma once

#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "formats/archive/mesh_format.h"
#include "player/camera.h"

namespace sokudo {

struct SceneMap {
  glm::dvec3 offset{0}, scale{1};
  glm::dmat3 to_frame{1.0};  // world -> the volume's own axes (orthonormal)
  bool rotated() const { return to_frame != glm::dmat3(1.0); }
  glm::dvec3 to_scene(const glm::dvec3& p) const { return (rotated() ? to_frame * (p - offset) : p - offset) * scale; }
  bool isotropic() const { return scale.x == scale.y && scale.y == scale.z; }
  double max_scale() const { return std::max(scale.x, std::max(scale.y, scale.z)); }
};

struct MeshViewSetup {
  glm::dmat4 view_proj{1};             // scene -> Vulkan clip space (x, y in [-w, w], z in [0, w])
  std::array<glm::dvec4, 6> planes{};  // inward, xyz unit: dot(n, p) + w >= 0 inside
  glm::dvec3 eye{0}, forward{0, 0, 1};
  bool ortho = false;
};
// The view matching ray_setup(camera, width, height): pixel (i, j)'s centre projects to the
// ray through i + 0.5, j + 0.5. Near and far planes enclose the sphere (center, radius).
MeshViewSetup mesh_view(const RaySetup& rays, uint32_t width, uint32_t height, const glm::dvec3& center, double radius);

// The cull test on one sphere + cone in scene space (cone_cutoff >= 1: no cone culling).
bool sphere_in_frustum(const MeshViewSetup& v, const glm::dvec3& c, double r);
bool cone_faces_away(const MeshViewSetup& v, const glm::dvec3& apex, const glm::dvec3& axis, double cutoff);

// A meshlet record moved to scene space (what the GPU tables hold): center and apex mapped,
// radius scaled by the largest axis scale (conservative), the cone axis turned with the map, and
// the cone dropped (cutoff 1) when the map is anisotropic (a non-uniform scale does not map a
// normal cone to a cone).
sok::MeshletRecord meshlet_in_scene(const sok::MeshletRecord& m, const SceneMap& map);

// Pages the views need: those whose bounding sphere meets any frustum, nearest first.
std::vector<uint32_t> select_pages(std::span<const sok::MeshPageRecord> pages, const SceneMap& map,
                                   std::span<const MeshViewSetup> views);

}  // namespace sokudo
