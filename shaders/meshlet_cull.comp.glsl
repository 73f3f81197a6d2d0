#version 450
// Meshlet culling for the portable draw path: one invocation per meshlet. A meshlet survives when
// its page is resident and, for at least one view (both eyes in --stereo), its bounding sphere is
// inside the frustum and its normal cone does not face entirely away. Survivors are appended to a
// compacted list and counted into the instance count of ONE indirect draw: instance i draws
// meshlet list[i] with 3 x max_triangles vertices (meshlet.vert.glsl), so a frame costs one draw
// call however many meshlets survive (per-draw cost dominates on software rasterisers).
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(local_size_x = SOKUDO_MESH_CULL_LOCAL) in;

void main() {
  uint m = gl_GlobalInvocationID.x;
  if (m >= V.counts.x) return;
  Meshlet M = meshlets[m];
  if (!meshlet_survives(M)) return;
  uint i = atomicAdd(draw.instance_count, 1u);
  draw_list[i] = m;
  atomicAdd(draw.triangles_drawn, meshlet_triangles(M));
}
