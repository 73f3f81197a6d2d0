#version 450
// Vertex pulling for the portable draw path: instance i draws meshlet draw_list[i], vertex =
// 3 * triangle + corner. The corner's local index, position and normal are decoded from the
// meshlet's resident page. Every instance has 3 x max_triangles vertices; those past the
// meshlet's own triangle count all land on one point outside the clip volume, so their
// triangles are rejected before rasterisation.
#extension GL_EXT_multiview : require
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(location = 0) out vec3 v_pos;
layout(location = 1) out vec3 v_normal;
layout(location = 2) flat out uint v_part;

void main() {
  Meshlet M = meshlets[draw_list[gl_InstanceIndex]];
  uint t = uint(gl_VertexIndex) / 3u, c = uint(gl_VertexIndex) % 3u;
  if (t >= meshlet_triangles(M)) {
    v_pos = vec3(0);
    v_normal = vec3(0, 0, 1);
    v_part = 0u;
    gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
    return;
  }
  uint page = meshlet_page(M);
  PageInfo pg = pages[page];
  uint base = page_slot[page] * V.counts.z;
  uint v = M.ranges.x + local_index(M, pg, base, t, c);
  v_pos = vertex_position(pg, base, v);
  v_normal = vertex_normal(pg, base, v);
  v_part = M.ranges.w;
  gl_Position = V.view_proj[gl_ViewIndex] * vec4(v_pos, 1.0);
}
