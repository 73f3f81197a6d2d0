#version 450
// Hardware meshlet path (VK_EXT_mesh_shader), mesh stage: one workgroup per surviving meshlet
// decodes its vertices and local triangles straight from the resident page (the same decoding as
// meshlet.vert.glsl) and emits them; meshlet.frag.glsl shades them as in the portable path.
#extension GL_EXT_mesh_shader : require
#extension GL_EXT_multiview : require
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(local_size_x = SOKUDO_MESH_MESH_GROUP) in;
layout(triangles, max_vertices = 256, max_primitives = 256) out;

struct TaskPayload {
  uint meshlets[SOKUDO_MESH_TASK_GROUP];
};
taskPayloadSharedEXT TaskPayload payload;

// Mesa 25.0 lavapipe (LLVM 15) crashes in LLVMBuildInsertElement while compiling a mesh shader
// that reads gl_ViewIndex in a pipeline without multiview; the index is therefore read only when
// the pipeline draws several views (MULTIVIEW, set by the renderer), and is 0 otherwise.
layout(constant_id = 4) const int MULTIVIEW = 0;

layout(location = 0) out vec3 v_pos[];
layout(location = 1) out vec3 v_normal[];
layout(location = 2) flat out uint v_part[];

void main() {
  Meshlet M = meshlets[payload.meshlets[gl_WorkGroupID.x]];
  uint page = meshlet_page(M);
  PageInfo pg = pages[page];
  uint base = page_slot[page] * V.counts.z;
  uint nv = meshlet_vertices(M), nt = meshlet_triangles(M);
  SetMeshOutputsEXT(nv, nt);
  const uint view = MULTIVIEW != 0 ? gl_ViewIndex : 0u;
  for (uint i = gl_LocalInvocationIndex; i < nv; i += SOKUDO_MESH_MESH_GROUP) {
    uint v = M.ranges.x + i;
    vec3 p = vertex_position(pg, base, v);
    v_pos[i] = p;
    v_normal[i] = vertex_normal(pg, base, v);
    v_part[i] = M.ranges.w;
    gl_MeshVerticesEXT[i].gl_Position = V.view_proj[view] * vec4(p, 1.0);
  }
  for (uint t = gl_LocalInvocationIndex; t < nt; t += SOKUDO_MESH_MESH_GROUP)
    gl_PrimitiveTriangleIndicesEXT[t] =
        uvec3(local_index(M, pg, base, t, 0u), local_index(M, pg, base, t, 1u), local_index(M, pg, base, t, 2u));
}
