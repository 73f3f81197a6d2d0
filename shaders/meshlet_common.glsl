// Declarations shared by the meshlet shaders (cull pass, vertex/fragment, task/mesh): the view
// uniforms, the meshlet and page tables, the page pool, and the decoding of one vertex.
//
// Space: the scene space the ray marcher uses (level-0 voxels of the volume in a mixed scene,
// model units shifted to the mesh's box otherwise). A page's vertices decode to scene space as
//   f32:  (p - anchor) * scale + base      q16:  q * scale + base
// (a scene whose volume is rotated in world: frame * (p - anchor) * scale + base, frame * (q * q_step)
// * scale + base, the rotation in MeshViewParams::frame)
// where anchor, base and scale come from PageInfo (base computed on the CPU in double, so meshes
// far from the origin keep their precision).
#extension GL_GOOGLE_include_directive : require
#include "config.h"

layout(constant_id = 0) const int POSITION_Q16 = 0;  // sok::PositionFormat
layout(constant_id = 1) const int NORMAL_OCT16 = 0;  // sok::NormalFormat
layout(constant_id = 2) const int CULL = 1;          // 0: --no-cull, everything is drawn
layout(constant_id = 3) const int WRITE_POSITION = 1;  // mixed scenes: the surface position target

layout(std140, binding = SOKUDO_MESH_BIND_VIEW) uniform MeshViewParams {
  mat4 view_proj[SOKUDO_MESH_MAX_VIEWS];           // scene space -> clip space
  vec4 eye[SOKUDO_MESH_MAX_VIEWS];                 // xyz camera position; w 1 = orthographic
  vec4 forward[SOKUDO_MESH_MAX_VIEWS];             // view direction (unit)
  vec4 planes[SOKUDO_MESH_MAX_VIEWS][6];           // inward frustum planes (xyz unit normal, w)
  vec4 palette[SOKUDO_MESH_PARTS_PALETTE];          // colour per part (part % palette size)
  uvec4 counts;                                    // x meshlets, y views, z slot size in uints, w cone culling on
  vec4 scale;                                      // xyz scene units per model unit; w 1 = rotated (frame)
  vec4 frame[3];                                   // columns of the world -> volume-axes rotation
} V;

// sok::MeshletRecord with sphere and cone moved to scene space on upload (in double).
struct Meshlet {
  vec4 sphere;    // center, radius
  vec4 cone;      // apex, cutoff
  vec4 axis;      // xyz axis, w = page (bits)
  uvec4 ranges;   // vertex_offset, triangle_offset, vertex_count | triangle_count << 16, part
};
layout(std430, binding = SOKUDO_MESH_BIND_MESHLETS) readonly buffer Meshlets { Meshlet meshlets[]; };

struct PageInfo {
  vec4 anchor;    // f32: model-space anchor (page box min)
  vec4 base;      // scene position of the anchor (q16: of q = 0)
  vec4 qscale;    // scene units per model unit (f32) or per q step (q16)
  uvec4 layout_;  // normals offset in uints, indices offset in bytes, -, -
};
layout(std430, binding = SOKUDO_MESH_BIND_PAGES) readonly buffer Pages { PageInfo pages[]; };
layout(std430, binding = SOKUDO_MESH_BIND_SLOTS) readonly buffer Slots { uint page_slot[]; };
layout(std430, binding = SOKUDO_MESH_BIND_POOL) readonly buffer Pool { uint pool[]; };
// The frame's one indirect draw (VkDrawIndirectCommand, then the triangle counter) and the
// compacted list of surviving meshlets it draws, one instance each.
struct DrawHeader {
  uint vertex_count, instance_count, first_vertex, first_instance;
  uint triangles_drawn, pad0, pad1, pad2;
};
layout(std430, binding = SOKUDO_MESH_BIND_DRAWS) buffer Draws {
  DrawHeader draw;
  uint draw_list[];
};

uint meshlet_page(Meshlet m) { return floatBitsToUint(m.axis.w); }
uint meshlet_triangles(Meshlet m) { return m.ranges.z >> 16; }
uint meshlet_vertices(Meshlet m) { return m.ranges.z & 0xffffu; }

uint pool_byte(uint base, uint byte_offset) {
  uint w = pool[base + (byte_offset >> 2)];
  return (w >> ((byte_offset & 3u) * 8u)) & 0xffu;
}

// Local vertex index of corner c (0..2) of triangle t of meshlet m, whose page starts at `base`.
uint local_index(Meshlet m, PageInfo pg, uint base, uint t, uint c) {
  return pool_byte(base, pg.layout_.y + (m.ranges.y + t) * 3u + c);
}

vec3 vertex_position(PageInfo pg, uint base, uint v) {
  if (POSITION_Q16 != 0) {
    uint xy = pool[base + v * 2u], zw = pool[base + v * 2u + 1u];
    vec3 q = vec3(float(xy & 0xffffu), float(xy >> 16), float(zw & 0xffffu));
    if (V.scale.w > 0.5) return (mat3(V.frame[0].xyz, V.frame[1].xyz, V.frame[2].xyz) * (q * pg.qscale.xyz)) * V.scale.xyz + pg.base.xyz;
    return q * pg.qscale.xyz + pg.base.xyz;
  }
  vec3 p = vec3(uintBitsToFloat(pool[base + v * 3u]), uintBitsToFloat(pool[base + v * 3u + 1u]),
                uintBitsToFloat(pool[base + v * 3u + 2u]));
  if (V.scale.w > 0.5) return (mat3(V.frame[0].xyz, V.frame[1].xyz, V.frame[2].xyz) * (p - pg.anchor.xyz)) * V.scale.xyz + pg.base.xyz;
  return (p - pg.anchor.xyz) * pg.qscale.xyz + pg.base.xyz;
}

vec3 vertex_normal(PageInfo pg, uint base, uint v) {
  vec3 n;
  if (NORMAL_OCT16 != 0) {
    vec2 e = unpackSnorm2x16(pool[base + pg.layout_.x + v]);
    n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    float t = max(-n.z, 0.0);
    n.x += n.x >= 0.0 ? -t : t;
    n.y += n.y >= 0.0 ? -t : t;
  } else {
    uint o = base + pg.layout_.x + v * 3u;
    n = vec3(uintBitsToFloat(pool[o]), uintBitsToFloat(pool[o + 1u]), uintBitsToFloat(pool[o + 2u]));
  }
  // Normals transform with the inverse transpose of the model -> scene map: turned (an orthonormal
  // rotation is its own inverse transpose), then divided by the diagonal scale.
  if (V.scale.w > 0.5) n = mat3(V.frame[0].xyz, V.frame[1].xyz, V.frame[2].xyz) * n;
  n = n / V.scale.xyz;
  float l = length(n);
  return l > 0.0 ? n / l : vec3(0, 0, 1);
}

// Whether meshlet m (sphere and cone already in scene space) can contribute to view v.
bool meshlet_visible(vec3 c, float r, vec3 apex, vec3 axis, float cutoff, uint v) {
  for (int i = 0; i < 6; ++i)
    if (dot(V.planes[v][i].xyz, c) + V.planes[v][i].w < -r) return false;
  if (V.counts.w != 0u && cutoff < 1.0) {
    vec3 dir = V.eye[v].w > 0.5 ? V.forward[v].xyz : normalize(apex - V.eye[v].xyz);
    if (dot(dir, axis) >= cutoff) return false;
  }
  return true;
}

// The cull decision both draw paths take (meshlet_cull.comp.glsl, meshlet.task.glsl): the
// meshlet's page is resident and, unless --no-cull, some view may see it.
bool meshlet_survives(Meshlet M) {
  if (page_slot[meshlet_page(M)] == SOKUDO_MESH_NOT_RESIDENT) return false;
  if (CULL == 0) return true;
  for (uint v = 0u; v < V.counts.y; ++v)
    if (meshlet_visible(M.sphere.xyz, M.sphere.w, M.cone.xyz, M.axis.xyz, M.cone.w, v)) return true;
  return false;
}
