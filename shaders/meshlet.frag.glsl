#version 450
// Phong shading with a head light (the light sits at the eye), a colour per part, two-sided so
// thin CAD sheets read from either side. Also writes the surface position in scene space, which
// the ray marcher uses to stop at the mesh in mixed scenes.
#extension GL_EXT_multiview : require
#extension GL_GOOGLE_include_directive : require
#include "meshlet_common.glsl"

layout(location = 0) in vec3 v_pos;
layout(location = 1) in vec3 v_normal;
layout(location = 2) flat in uint v_part;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_pos;

void main() {
  uint view = gl_ViewIndex;
  vec3 l = V.eye[view].w > 0.5 ? -V.forward[view].xyz : normalize(V.eye[view].xyz - v_pos);
  vec3 n = normalize(v_normal);
  if (dot(n, l) < 0.0) n = -n;
  float diff = max(dot(n, l), 0.0);
  // Head light: the view direction equals the light direction, so R.V = 2 (N.L)^2 - 1.
  float spec = pow(max(2.0 * diff * diff - 1.0, 0.0), 32.0);
  vec3 base = V.palette[v_part % uint(SOKUDO_MESH_PARTS_PALETTE)].rgb;
  out_color = vec4(clamp(base * (0.2 + 0.8 * diff) + vec3(0.2 * spec), 0.0, 1.0), 1.0);
  if (WRITE_POSITION != 0) out_pos = vec4(v_pos, 1.0);
}
