#version 450
// Hardware meshlet path (VK_EXT_mesh_shader), task stage: one invocation per meshlet, the same
// residency + frustum + normal-cone test as the portable cull pass (meshlet_visible in
// meshlet_common.glsl, any view), survivors compacted in shared memory and handed to one mesh
// workgroup each.
#extension GL_EXT_mesh_shader : require
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(local_size_x = SOKUDO_MESH_TASK_GROUP) in;

struct TaskPayload {
  uint meshlets[SOKUDO_MESH_TASK_GROUP];
};
taskPayloadSharedEXT TaskPayload payload;
shared uint survivors;

void main() {
  if (gl_LocalInvocationIndex == 0u) survivors = 0u;
  barrier();
  uint m = gl_GlobalInvocationID.x;
  if (m < V.counts.x) {
    Meshlet M = meshlets[m];
    if (meshlet_survives(M)) {
      uint i = atomicAdd(survivors, 1u);
      payload.meshlets[i] = m;
      atomicAdd(draw.instance_count, 1u);
      atomicAdd(draw.triangles_drawn, meshlet_triangles(M));
    }
  }
  barrier();
  EmitMeshTasksEXT(survivors, 1u, 1u);
}
