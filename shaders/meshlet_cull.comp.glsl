#version 450
// Meshlet culling for the portable draw path: one invocation per meshlet. A meshlet survives when
// its page is resident and, for at least one view (both eyes in --stereo), its bounding sphere is
// inside the frustum and its normal cone does not face entirely away. Survivors become indirect
// draws (first instance = meshlet index, 3 vertices per triangle, pulled in meshlet.vert.glsl).
// COMPACT: survivors are packed and counted for vkCmdDrawIndirectCount; otherwise every meshlet
// owns one command and culled ones draw nothing.
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(local_size_x = SOKUDO_MESH_CULL_LOCAL) in;

struct DrawCommand {
  uint vertex_count, instance_count, first_vertex, first_instance;
};
layout(std430, binding = SOKUDO_MESH_BIND_DRAWS) buffer Draws {
  uint draw_count;
  uint triangles_drawn;
  uint pad0, pad1;
  DrawCommand draws[];
};

void main() {
  uint m = gl_GlobalInvocationID.x;
  if (m >= V.counts.x) return;
  Meshlet M = meshlets[m];
  bool visible = page_slot[meshlet_page(M)] != SOKUDO_MESH_NOT_RESIDENT;
  if (visible && CULL != 0) {
    bool any = false;
    for (uint v = 0u; v < V.counts.y; ++v)
      any = any || meshlet_visible(M.sphere.xyz, M.sphere.w, M.cone.xyz, M.axis.xyz, M.cone.w, v);
    visible = any;
  }
  uint tris = meshlet_triangles(M);
  if (COMPACT != 0) {
    if (!visible) return;
    uint i = atomicAdd(draw_count, 1u);
    draws[i] = DrawCommand(tris * 3u, 1u, 0u, m);
    atomicAdd(triangles_drawn, tris);
  } else {
    draws[m] = DrawCommand(visible ? tris * 3u : 0u, visible ? 1u : 0u, 0u, m);
    if (visible) {
      atomicAdd(draw_count, 1u);
      atomicAdd(triangles_drawn, tris);
    }
  }
}
