#version 450
// Ray marcher for bricked volumes: one invocation per pixel.
//
// Space: level-0 voxel coordinates, voxel i spans [i, i+1) with its value at i + 0.5. A level-L
// position is p * 2^-L. Sample positions along a ray are a fixed recurrence (step scaled by the
// level sampled), so skipping a brick never moves the samples that remain: images with and
// without skipping agree.
// Empty-space skipping: a page entry with SOKUDO_PT_SKIP is transparent under the current
// transfer function over the brick and its 26 neighbours (set on the CPU from the directory's
// min/max), so no sample that touches it can contribute. Missing bricks fall back to the
// nearest coarser resident level and are reported in the feedback buffer.
// MODE (specialization constant 0) picks dvr / mip / iso; the compiler removes the other paths,
// so each mode is its own pipeline. MESH (constant 1) is on in mixed scenes: the meshes were drawn
// first, every ray stops at the surface the draw pass recorded for its pixel, and what the volume
// accumulated in front is composited over the shaded surface (dvr: front-to-back "over"; mip: the
// maximum in front, as grey emission of opacity g over the surface; iso: the first of the two). Sources: Engel et al., Real-Time Volume Graphics (2006),
// ch. 7-8 (opacity correction, early termination, empty-space skipping); Hadwiger et al.,
// "Interactive volume exploration of petascale microscopy data streams" (2012) for the page
// table with ray-reported misses.
#extension GL_GOOGLE_include_directive : require
#include "config.h"

layout(local_size_x = SOKUDO_LOCAL_X, local_size_y = SOKUDO_LOCAL_Y) in;
layout(constant_id = 0) const int MODE = SOKUDO_MODE_DVR;
layout(constant_id = 1) const int MESH = 0;
// Lighting is its own pipeline: the gradient's six fetches inside the dvr loop cost lavapipe ~2.5x
// per frame even where no sample takes the branch, so unlit pictures compile without it.
layout(constant_id = 2) const int SHADE = 0;
// dvr on anisotropic voxels: a sample's world length varies per ray, so its opacity correction is a
// pow in the loop; otherwise the transfer function's row for the level has it (SOKUDO_LUT_ROWS).
layout(constant_id = 3) const int STRETCH = 0;

layout(std140, binding = SOKUDO_BIND_FRAME) uniform FrameParams {
  vec4 eye;           // xyz perspective origin; w 1 = orthographic
  vec4 corner;        // ortho: position of pixel (0,0)'s corner; persp: its direction; w: first pixel (R)
  vec4 du;            // per column (position or direction); w = pixel footprint in voxels (ortho) or per unit distance
  vec4 dv;            // per row; w = lod bias
  vec4 forward;       // ortho ray direction; w = step in voxels
  vec4 dims;          // level-0 dims; w = level count
  vec4 clip_lo;       // w = jitter (1 on)
  vec4 clip_hi;       // w = iso value (window units)
  vec4 atlas_inv;     // 1 / atlas texels; w the dispatch's row stride (read through R)
  uvec4 atlas_slots;  // slots along x, y (z implied); z = frame; w = image width
  vec4 value_map;     // window units = unorm * x + y; z = step (opacity correction exponent); w = mesh layer (eye)
  vec4 cells;         // dvr: transparent at or below x, at or above y (window units); z 1 = leap over cells;
                      // w 1 = look up once per cell
  vec4 content_lo;    // the box of every brick not skipped (level-0 voxels): outside it a ray meets nothing
  vec4 content_hi;
  vec4 world;         // xyz: spacing / smallest spacing (a voxel's world extent, relative); w 1 = anisotropic
  vec4 light;         // xyz: unit direction towards the key light (world)
  uvec4 level_grid[SOKUDO_MAX_LEVELS];  // bricks along x, y, z; w = first page entry
  vec4 level_scale[SOKUDO_MAX_LEVELS];  // xyz level dims; w = 2^-L
  // Per level, the box (level-0 voxels) of its bricks not skipped: a sample at that level outside
  // it meets nothing (empty: lo > hi).
  vec4 level_content_lo[SOKUDO_MAX_LEVELS];
  vec4 level_content_hi[SOKUDO_MAX_LEVELS];
} F;

// The same buffer as a storage buffer, read once per ray for the camera's vectors: lavapipe inlines
// uniform-buffer values that reach a branch and recompiles the shader whenever they change, which
// for the camera is every frame of a moving view; the loop keeps reading the uniform buffer
// (which the driver can hoist out of it).
// Also the dispatch's per-frame layout: corner.w the first pixel (x | y << 16), atlas_inv.w the row
// stride (bits of uints).
layout(std430, binding = SOKUDO_BIND_RAYS) readonly buffer Rays {
  vec4 eye, corner, du, dv, forward, dims_, clip_lo_, clip_hi_, atlas_inv;
} R;
layout(std430, binding = SOKUDO_BIND_PAGES) readonly buffer Pages { uint pages[]; };
// MIP also skips every brick whose largest sample (its max dilated by the neighbours) cannot beat
// the ray's running maximum; 0xffff everywhere with --no-skip.
layout(std430, binding = SOKUDO_BIND_BRICK_MAX) readonly buffer BrickMax { uint brick_max[]; };
layout(std430, binding = SOKUDO_BIND_CELLS) readonly buffer Cells { uint cell_range[]; };
layout(std430, binding = SOKUDO_BIND_FEEDBACK) buffer Feedback { uint reserved; uint requested[]; };
layout(binding = SOKUDO_BIND_LUT) uniform sampler1D lut;
layout(binding = SOKUDO_BIND_OUTPUT, rgba8) uniform writeonly image2D out_image;
layout(binding = SOKUDO_BIND_MESH_COLOR, rgba8) uniform readonly image2DArray mesh_color;
layout(binding = SOKUDO_BIND_MESH_POS, rgba32f) uniform readonly image2DArray mesh_pos;
#if SOKUDO_SPARSE
layout(binding = SOKUDO_BIND_VOLUME) uniform sampler3D level_images[SOKUDO_MAX_LEVELS];
#else
layout(binding = SOKUDO_BIND_VOLUME) uniform sampler3D atlas;
#endif

const vec3 kBrick = vec3(SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z);

uint page_index(vec3 p0, int L, out uvec3 b) {
  vec3 pl = p0 * F.level_scale[L].w;
  uvec3 g = F.level_grid[L].xyz;
  b = min(uvec3(max(floor(pl / kBrick), vec3(0))), g - 1u);
  return F.level_grid[L].w + b.x + g.x * (b.y + g.y * b.z);
}

// A page entry's slot, as coordinates in the slot grid (config.h: resident and fallback entries).
uvec3 slot_of(uint e) {
  return (uvec3(e) >> uvec3(SOKUDO_PT_SLOT_SHIFT, SOKUDO_PT_SLOT_SHIFT + 8u, SOKUDO_PT_SLOT_SHIFT + 16u)) & 255u;
}

// Where the values wanted at level L in its brick b (page entry e) come from: the brick's own
// voxels, or the nearest coarser resident brick's the entry names, or a constant (>= 0). Found
// once per brick visit; fetch_at then reads any point of the brick with one texture access and no
// branch (on a CPU device every branch of the loop body runs for every lane of a SIMD group).
struct Source {
  int level;       // the level read (L, or the coarser one the entry names)
  float scale;     // level-0 voxels to that level's
  vec3 lo;         // atlas: the read brick's first voxel (that level's voxels); sparse: the image's size
  vec3 origin;     // atlas: its first voxel's texel in the atlas
  float constant;  // >= 0: the value everywhere
};

Source source_of(int L, uvec3 b, uint e) {
  uint state = e & SOKUDO_PT_STATE_MASK;
  bool own = state == SOKUDO_PT_RESIDENT || state == SOKUDO_PT_CONSTANT;
  uint up = own ? 0u : (e >> SOKUDO_PT_UP_SHIFT) & SOKUDO_PT_UP_MASK;
  bool constant = state == SOKUDO_PT_CONSTANT || (!own && (e & SOKUDO_PT_FALLBACK_CONSTANT) != 0u);
  Source src;
  src.level = L + int(up);
  src.scale = F.level_scale[src.level].w;
  src.constant = constant ? float(e >> SOKUDO_PT_VALUE_SHIFT) / 65535.0 : -1.0;
#if SOKUDO_SPARSE
  // Level images are padded to whole bricks.
  src.lo = vec3(F.level_grid[src.level].xyz) * kBrick;
  src.origin = vec3(0);
#else
  // Brick boundaries nest, so the level-Lf brick holding b is b >> up.
  src.lo = vec3(b >> up) * kBrick;
  src.origin = vec3(slot_of(e)) * vec3(SOKUDO_SLOT_X, SOKUDO_SLOT_Y, SOKUDO_SLOT_Z) + float(SOKUDO_APRON);
#endif
  return src;
}

// The value (unorm of the archive's value range) at p0 from `src`.
float fetch_at(vec3 p0, Source src) {
  vec3 pl = p0 * src.scale;
#if SOKUDO_SPARSE
  vec3 uv = pl / src.lo;
  float v;
  // No descriptor indexing on the portable baseline: constant indices only.
  switch (src.level) {
    case 0: v = texture(level_images[0], uv).r; break;
    case 1: v = texture(level_images[1], uv).r; break;
    case 2: v = texture(level_images[2], uv).r; break;
    case 3: v = texture(level_images[3], uv).r; break;
    case 4: v = texture(level_images[4], uv).r; break;
    case 5: v = texture(level_images[5], uv).r; break;
    case 6: v = texture(level_images[6], uv).r; break;
    case 7: v = texture(level_images[7], uv).r; break;
    case 8: v = texture(level_images[8], uv).r; break;
    case 9: v = texture(level_images[9], uv).r; break;
    case 10: v = texture(level_images[10], uv).r; break;
    default: v = texture(level_images[11], uv).r; break;
  }
#else
  vec3 texel = src.origin + clamp(pl - src.lo, vec3(0), kBrick);
  float v = textureLod(atlas, texel * F.atlas_inv.xyz, 0.0).r;
#endif
  return src.constant >= 0.0 ? src.constant : v;
}

// The value at p0 wanted at level L, given its brick b and page entry e at that level.
float fetch(vec3 p0, int L, uvec3 b, uint e) { return fetch_at(p0, source_of(L, b, e)); }

// Flags a wanted entry the ray found missing, for the streamer.
void report(uint idx, uint e) {
  if ((e & SOKUDO_PT_STATE_MASK) == SOKUDO_PT_MISSING) requested[idx] = 1u;
}

// Value at p0 wanted at level L (the iso gradient's samples, off the loop).
float sample_volume(vec3 p0, int L) {
  uvec3 b;
  uint idx = page_index(p0, L, b);
  uint e = pages[idx];
  report(idx, e);
  return fetch(p0, L, b, e);
}

// 2^k for an integer k in [-126, 127], from its bits (exact; no exp2 in the loop).
float exp2i(int k) { return intBitsToFloat((k + 127) << 23); }

// floor(log2(max(footprint, 1)) + bias) as the exponent of max(footprint, 1) * 2^bias: the same
// level with integer operations only (a log2 on every step cost ~4% of an MRI frame on lavapipe).
int lod_at(float t) {
  float footprint = F.eye.w > 0.5 ? F.du.w : F.du.w * max(t, 1e-3);
  int lod = (floatBitsToInt(max(footprint, 1.0) * exp2(F.dv.w)) >> 23) - 127;
  return clamp(lod, 0, int(F.dims.w) - 1);
}

float window_of(float unorm) { return unorm * F.value_map.x + F.value_map.y; }

// The transfer function at w for a level-L sample: its colour, and its opacity corrected for the
// step * 2^L voxels it stands for (the row of level L; entries are filtered within a row only).
vec4 tf_level(float w, int L) {
  float n = float(SOKUDO_LUT_SIZE);
  return textureLod(lut, (float(L) * n + clamp(w, 0.0, 1.0) * (n - 1.0) + 0.5) / (n * float(SOKUDO_LUT_ROWS)), 0.0);
}

vec4 tf(float w) { return tf_level(w, 0); }

// Ray parameter (relative to the entry) a hair before the footprint asks for level L + 1: the
// level only grows along a ray (perspective footprint); orthographic views keep one level.
float level_change_s(int L, float tn) {
  if (F.eye.w > 0.5 || L >= int(F.dims.w) - 1) return 1e30;
  return exp2i(L + 1) * exp2(-F.dv.w) / F.du.w * 0.99999 - tn;
}

// Whether values in [lo, hi] (window units) cannot change the ray: dvr transparent, mip below the
// ray's maximum mx, iso on the side of the surface the ray's previous sample is on.
bool clear_range(uint r, float mx, float prev, bool have_prev) {
  float lo = window_of(float(r & 0xffffu) / 65535.0), hi = window_of(float(r >> 16) / 65535.0);
  if (MODE == SOKUDO_MODE_DVR) return hi <= F.cells.x || lo >= F.cells.y;
  if (MODE == SOKUDO_MODE_MIP) return hi < mx;
  float iso = F.clip_hi.w;
  return have_prev && (hi < iso ? prev < iso : (lo >= iso && prev >= iso));
}

// Ray parameter where the ray leaves the box [lo, lo + size) (level-0 voxels).
float box_exit(vec3 lo, vec3 size, vec3 po, vec3 inv_d) {
  vec3 ia = (lo - po) * inv_d, ib = (lo + size - po) * inv_d;
  return min(min(max(ia.x, ib.x), max(ia.y, ib.y)), max(ia.z, ib.z));
}

// Cells: how many lattice steps (of dts from s) a ray may leap at p0 in the resident brick b of
// level L (page entry e) because the brick's own range (its voxels and the one around), or else
// the cell's there, cannot change the ray; 0 to sample as usual. dvr and mip leap to the first
// step past the brick or cell; iso to the last step inside it, which is then sampled, so the
// crossing test after it sees the same sample as without leaping.
float cell_leap(vec3 p0, int L, uvec3 b, uint e, float s, float dts, float s_end, vec3 po, vec3 inv_d, float mx,
                float prev, bool have_prev, vec3 fwd, uint oct3, out float cell_exit) {
  bool on = F.cells.z > 0.5 && (e & SOKUDO_PT_STATE_MASK) == SOKUDO_PT_RESIDENT;
  vec3 local = clamp(p0 * F.level_scale[L].w - vec3(b) * kBrick, vec3(0), kBrick);
  uvec3 c = min(uvec3(local) / uint(SOKUDO_CELL), uvec3(SOKUDO_CELLS_X - 1, SOKUDO_CELLS_Y - 1, SOKUDO_CELLS_Z - 1));
  uvec3 slot = slot_of(e);
  // Only a resident entry names a slot (the load runs for every lane: keep it in bounds).
  uint base = on ? (slot.x + F.atlas_slots.x * (slot.y + F.atlas_slots.y * slot.z)) * uint(SOKUDO_CELL_RECORD) : 0u;
  bool brick_clear = clear_range(cell_range[base + uint(SOKUDO_CELLS_PER_BRICK)], mx, prev, have_prev);
  uint cell = c.x + uint(SOKUDO_CELLS_X) * (c.y + uint(SOKUDO_CELLS_Y) * c.z);
  bool cell_clear = clear_range(cell_range[base + cell], mx, prev, have_prev);
  float inv = 1.0 / F.level_scale[L].w;
  vec3 blo = vec3(b) * kBrick;
  // dvr: the clear cells' run towards the ray's octant (cell_runs, player/brick_cells.h), a box of
  // (k + 1)^3 clear cells from this one; mip and iso: the cell alone (their clear test is per ray).
  float k_run = MODE == SOKUDO_MODE_DVR ? float((cell_range[base + uint(SOKUDO_CELL_RUNS) + cell] >> oct3) & 7u) : 0.0;
  vec3 clo = vec3(c) - k_run * (1.0 - fwd);
  // One box exit, of the brick or of the cells (selected, not branched: a SIMD group would run both).
  vec3 box_lo = brick_clear ? blo : blo + clo * float(SOKUDO_CELL);
  vec3 box_size = brick_clear ? kBrick : vec3(float(SOKUDO_CELL) * (k_run + 1.0));
  float exit_s = box_exit(box_lo * inv, box_size * inv, po, inv_d);
  cell_exit = box_exit((blo + vec3(c) * float(SOKUDO_CELL)) * inv, vec3(float(SOKUDO_CELL) * inv), po, inv_d);
  // Steps strictly inside (a hundredth of a step short of the exit, against rounding).
  float k = floor((min(exit_s, s_end) - s) / dts - 0.01) + (MODE == SOKUDO_MODE_ISO ? 0.0 : 1.0);
  return on && (brick_clear || cell_clear) && k >= 1.0 ? k : 0.0;
}

// Hash for jittered starts: fixed per pixel, so a repeated view renders the same image.
float hash12(uvec2 p) {
  uint h = p.x * 1664525u + p.y * 1013904223u;
  h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
  return float(h & 0xffffffu) / 16777216.0;
}

// The surface normal at p (level L) in world space, facing the viewer (d: the ray, voxel space):
// central differences one level-L voxel apart, across brick borders through the page table; the
// voxel-space gradient becomes a world one by dividing by the spacing (F.world), as a direction
// through the same scale. w: how much of a surface there is, from 0 (flat: the normal faces the
// viewer) to 1 where the window-unit gradient reaches 0.05 per voxel.
vec4 surface_normal(vec3 p, int L, vec3 d) {
  float h = 1.0 / F.level_scale[L].w;
  vec3 g = vec3(sample_volume(p + vec3(h, 0, 0), L) - sample_volume(p - vec3(h, 0, 0), L),
                sample_volume(p + vec3(0, h, 0), L) - sample_volume(p - vec3(0, h, 0), L),
                sample_volume(p + vec3(0, 0, h), L) - sample_volume(p - vec3(0, 0, h), L));
  vec3 v = -normalize(d * F.world.xyz);  // towards the eye, world
  float surface = clamp(length(g) * abs(F.value_map.x) / (2.0 * h) / 0.05, 0.0, 1.0);
  g /= F.world.xyz;
  if (dot(g, g) < 1e-20) return vec4(v, 0.0);
  vec3 n = -normalize(g);
  return vec4(dot(n, v) < 0.0 ? -n : n, surface);
}

// Two lights, both white: a key light from the upper left in front (F.light) and a head light at
// the eye; Lambert diffuse, Blinn-Phong highlight of the key light (player/README.md "Shading").
vec3 shade(vec3 base, vec3 n, vec3 d) {
  vec3 v = -normalize(d * F.world.xyz);
  vec3 l = F.light.xyz;
  float diffuse = 0.55 * max(dot(n, l), 0.0) + 0.35 * max(dot(n, v), 0.0);
  float highlight = 0.3 * pow(max(dot(n, normalize(l + v)), 0.0), 40.0);
  return base * (0.2 + diffuse) + vec3(highlight);
}

// A dvr sample's colour lit as far as it lies on a surface: homogeneous material keeps its
// transfer-function colour (so shading changes nothing where there is no surface to shade).
vec3 lit(vec3 base, vec3 p, int L, vec3 d) {
  vec4 n = surface_normal(p, L, d);
  return n.w > 0.0 ? mix(base, shade(base, n.xyz, d), n.w) : base;
}

// The iso crossing between samples (s0, w0) and (s1, w1) that bracket it: a secant step, then a
// second secant step in the half that still brackets the value (one more fetch, once per ray).
vec3 refine_crossing(vec3 po, vec3 d, float s0, float w0, float s1, float w1, float iso, int L) {
  float s = s0 + clamp((iso - w0) / (w1 - w0), 0.0, 1.0) * (s1 - s0);
  float w = window_of(sample_volume(po + s * d, L));
  if ((w0 < iso) != (w < iso)) {
    s1 = s, w1 = w;
  } else {
    s0 = s, w0 = w;
  }
  if (w1 != w0) s = s0 + clamp((iso - w0) / (w1 - w0), 0.0, 1.0) * (s1 - s0);
  return po + s * d;
}

bool slab(vec3 o, vec3 d, vec3 lo, vec3 hi, out float t0, out float t1) {
  vec3 inv = 1.0 / d;
  vec3 a = (lo - o) * inv, c = (hi - o) * inv;
  vec3 mn = min(a, c), mx = max(a, c);
  t0 = max(max(mn.x, mn.y), max(mn.z, 0.0));
  t1 = min(min(mx.x, mx.y), mx.z);
  return t1 > t0;
}

// The part [a, b] of the ray's [t0, t1] where it can meet content: along the ray each level L is
// sampled over its own distance range (lod_at grows with distance in perspective; one level in
// ortho), and there only inside that level's content box. A ray that misses them all is done
// before its loop; one that passes far from the content at the fine levels and behind it at the
// coarse ones starts where it first can meet something. Margins a hundredth of a voxel and a
// 10^-4 of the level distances wide keep every sample that lies in a box.
bool content_span(vec3 o, vec3 dd, vec3 lo, vec3 hi, float t0, float t1, out float a, out float b) {
  a = 1e30;
  b = -1e30;
  int L0 = lod_at(t0), L1 = lod_at(t1);
  for (int L = L0; L <= L1; ++L) {
    float u0 = L == L0 ? t0 : max(t0, exp2(float(L) - F.dv.w) / F.du.w * 0.9999);
    float u1 = L == L1 ? t1 : min(t1, exp2(float(L) + 1.0 - F.dv.w) / F.du.w * 1.0001);
    float c0, c1;
    if (slab(o, dd, max(lo, F.level_content_lo[L].xyz), min(hi, F.level_content_hi[L].xyz), c0, c1)) {
      c0 = max(c0 - 0.01, u0);
      c1 = min(c1 + 0.01, u1);
      if (c1 > c0) {
        a = min(a, c0);
        b = max(b, c1);
      }
    }
  }
  return b > a;
}

void main() {
  uvec2 size = uvec2(imageSize(out_image));
  // The dispatch covers the pixels whose rays can meet the content box, from this origin.
  uint origin = floatBitsToUint(R.corner.w);
  // Rows of workgroups in a stride order (coprime to the row count), so that a device handing each
  // thread a contiguous run of workgroups gives each rows from all over the picture.
  uint stride = floatBitsToUint(R.atlas_inv.w);
  uvec2 tile = uvec2(gl_WorkGroupID.x, (gl_WorkGroupID.y * stride) % gl_NumWorkGroups.y);
  // Invocations to pixels in 4x2 tiles (eight invocations in a row run as one SIMD group on a CPU
  // device): a group's rays stay closer together than along one row of eight, so they agree more
  // often on when to look up, leap or stop.
  uint i = gl_LocalInvocationIndex;
  uvec2 in_tile = uvec2(((i >> 3u) & 1u) * 4u + (i & 3u), (i >> 4u) * 2u + ((i >> 2u) & 1u));
  uvec2 px = tile * uvec2(gl_WorkGroupSize.xy) + in_tile + uvec2(origin & 0xffffu, origin >> 16);
  if (px.x >= size.x || px.y >= size.y) return;
  vec2 c = vec2(px) + 0.5;
  vec3 o, d;
  if (F.eye.w > 0.5) {
    o = R.corner.xyz + c.x * R.du.xyz + c.y * R.dv.xyz;
    d = R.forward.xyz;
  } else {
    o = R.eye.xyz;
    d = normalize(R.corner.xyz + c.x * R.du.xyz + c.y * R.dv.xyz);
  }
  // Avoid division by exact zero in the slab test while keeping axis-aligned rays exact.
  vec3 dd = vec3(abs(d.x) < 1e-12 ? 1e-12 : d.x, abs(d.y) < 1e-12 ? 1e-12 : d.y, abs(d.z) < 1e-12 ? 1e-12 : d.z);
  vec3 lo = max(F.clip_lo.xyz, vec3(0)), hi = min(F.clip_hi.xyz, F.dims.xyz);
  float tn, tf_;
  // The surface drawn into this pixel, if any: the ray ends there.
  vec4 surface = vec4(0);
  float t_surface = 1e30;
  if (MESH != 0) {
    ivec3 mp = ivec3(px, int(F.value_map.w));
    vec4 hit = imageLoad(mesh_pos, mp);
    if (hit.w > 0.5) {
      surface = imageLoad(mesh_color, mp);
      t_surface = dot(hit.xyz - o, d);
    }
  }
  vec3 acc = vec3(0);
  float alpha = 0.0;
  float mx = -1e30;
  vec3 hit_p = vec3(0);  // iso: where the ray crosses the surface (hit_L >= 0)
  int hit_L = -1;
  bool hit_volume = slab(o, dd, lo, hi, tn, tf_);
  tf_ = min(tf_, t_surface);
  // The content: samples before it are leapt over like a skipped brick (the lattice stays that of
  // the whole box, so the samples taken are those of an unskipped ray) and the ray ends after it.
  float c_in, c_out;
  hit_volume = hit_volume && slab(o, dd, max(lo, F.content_lo.xyz), min(hi, F.content_hi.xyz), c_in, c_out);
  hit_volume = hit_volume && content_span(o, dd, lo, hi, max(tn, c_in), min(tf_, c_out), c_in, c_out);
  tf_ = min(tf_, c_out);
  if (hit_volume && tf_ > tn) {
    // dvr: --step is in units of the smallest spacing. Along this ray one voxel-space unit spans
    // `stretch` of them, so the voxel-space step shrinks where the ray crosses coarse axes (to a
    // sixteenth at most) and the opacity exponent is the world length a sample stands for. mip and
    // iso step in voxels: a maximum or a crossing does not depend on the world length of a step,
    // and voxel steps keep axis-aligned samples on voxel centres.
    float stretch = MODE == SOKUDO_MODE_DVR && F.world.w > 0.5 ? length(d * F.world.xyz) : 1.0;
    float dt = F.forward.w / min(stretch, 16.0);
    float opacity_exp = stretch == 1.0 ? F.value_map.z : dt * stretch;
    vec3 po = o + tn * d;  // entry point
    vec3 inv_d = 1.0 / dd;
    // Unjittered rays start at the first voxel centre, or half a step in when the step is
    // shorter (midpoint rule): with the half-open end test below, a span that is a multiple of
    // the step gets exactly span / step samples, jittered or not, so opacity-corrected
    // compositing integrates the full depth at every step.
    float start = F.clip_lo.w > 0.5 ? hash12(px) * dt : min(0.5, 0.5 * dt);
    float span = tf_ - tn;
    float prev = 0.0;
    bool have_prev = false;
    float iso = F.clip_hi.w;
    // Samples sit on one lattice per level: while the level L stays the same, sample j is at
    // s = seg + j * step * 2^L, and where the level changes a new segment starts at that sample
    // (so the step grows with the level sampled: coarse levels cost coarse work). Skipping a
    // brick jumps j over the lattice points inside it in one step, so the samples that remain
    // are exactly those of an unskipped ray, and a skipped brick costs one iteration however
    // deep it is.
    int max_steps = int(span / dt) + 2;
    float seg = start, prev_s = start;
    int L = lod_at(tn + start);
    float dts = dt * exp2i(L);
    float j = 0.0;
    float s_in = c_in - tn;  // where the content box begins
    // The ray's octant (cell_runs): fwd = 1 along the axes it moves up.
    vec3 fwd = vec3(greaterThanEqual(dd, vec3(0)));
    uint oct3 = ((dd.x < 0.0 ? 1u : 0u) | (dd.y < 0.0 ? 2u : 0u) | (dd.z < 0.0 ? 4u : 0u)) * 3u;
    // Up to the content: the main loop's leaps over samples before s_in (a skipped region), level
    // changes included, without its page-table reads, so the lattice is the same.
    for (int k = 0; k < int(SOKUDO_MAX_LEVELS) * 2 + 2; ++k) {
      float s = seg + j * dts;
      if (s >= s_in || s >= span) break;
      int Ls = lod_at(tn + s);
      if (Ls != L) {
        seg = s, j = 0.0, L = Ls, dts = dt * exp2i(L);
        continue;
      }
      j += max(1.0, floor((min(min(s_in, span), level_change_s(L, tn)) - s) / dts));
    }
    // What the last lookup found holds until s_known: the same level, brick and cell, whose
    // verdict (sample it) cannot change inside it, so the steps within a cell look nothing up.
    float s_known = -1.0;
    uvec3 b = uvec3(0);
    uint e = 0u;
    Source src;
    for (int k = 0; k < max_steps; ++k) {
      float s = seg + j * dts;
      if (s >= span) break;
      vec3 p = po + s * d;
      if (s >= s_known) {
        int Ls = lod_at(tn + s);
        if (Ls != L) {  // a new segment from this sample on
          seg = s, j = 0.0, L = Ls, dts = dt * exp2i(L);
        }
        uint idx = page_index(p, L, b);
        e = pages[idx];
        bool skip = (e & SOKUDO_PT_SKIP) != 0u || s < s_in;
        // MIP: neither can a brick whose largest sample cannot beat the ray's maximum so far.
        if (MODE == SOKUDO_MODE_MIP && !skip) skip = window_of(float(brick_max[idx]) / 65535.0) < mx;
        if (skip) {
          // Over the whole skipped region the entry names: its ancestor `reach` levels up.
          uint st = e & SOKUDO_PT_STATE_MASK;
          bool own = (e & SOKUDO_PT_SKIP) != 0u && (st == SOKUDO_PT_RESIDENT || st == SOKUDO_PT_CONSTANT);
          uint reach = own ? (e >> SOKUDO_PT_UP_SHIFT) & SOKUDO_PT_UP_MASK : 0u;
          float inv = 1.0 / F.level_scale[L].w;
          vec3 blo = vec3((b >> reach) << reach) * kBrick * inv, bhi = blo + kBrick * float(1u << reach) * inv;
          vec3 ia = (blo - po) / dd, ib = (bhi - po) / dd;
          float exit_s = s < s_in ? s_in : min(min(max(ia.x, ib.x), max(ia.y, ib.y)), max(ia.z, ib.z));
          // Stop where the level changes too: the coarser brick there may not be skippable. The
          // level only grows along a ray (perspective footprint), so the jump stops a hair before
          // the distance where it would change. Rounding down never passes the first lattice
          // point beyond the exit; at least one step is taken (s lies in the skipped brick).
          float s_end = min(min(exit_s, span), level_change_s(L, tn));
          j += max(1.0, floor((s_end - s) / dts));
          have_prev = false;
          continue;
        }
        float s_stop = min(span, level_change_s(L, tn));
        float cell_exit;
        float leap = cell_leap(p, L, b, e, s, dts, s_stop, po, inv_d, mx, prev, have_prev, fwd, oct3, cell_exit);
        if (leap > 0.0) {
          j += leap;
          continue;
        }
        report(idx, e);
        src = source_of(L, b, e);
        // A thousandth of a voxel short of the exit: a sample on the border looks it up again.
        s_known = F.cells.w > 0.5 ? min(cell_exit - 1e-3, s_stop) : s;
      }
      float w = window_of(fetch_at(p, src));
      if (MODE == SOKUDO_MODE_MIP) {
        mx = max(mx, w);
      } else if (MODE == SOKUDO_MODE_DVR) {
        vec4 cs = tf_level(w, L);
        // Anisotropic: the row has the correction for step * 2^L; this sample stands for
        // opacity_exp * 2^L voxels of the smallest spacing.
        float a = STRETCH != 0 ? 1.0 - pow(1.0 - cs.a, opacity_exp / F.value_map.z) : cs.a;
        // Lit only where the sample can change the pixel: transparent space costs no gradient.
        if (SHADE != 0 && a > 0.25 / 255.0) cs.rgb = lit(cs.rgb, p, L, d);
        acc += (1.0 - alpha) * a * cs.rgb;
        alpha += (1.0 - alpha) * a;
        // Early ray termination once what remains cannot change the pixel by half a grey level.
        if (alpha >= 1.0 - 0.5 / 255.0) break;
      } else {
        if (have_prev && (prev < iso) != (w < iso)) {
          // The crossing is shaded after the loop: six gradient samples inside the loop body
          // would cost every lane of a SIMD group their time on every step.
          hit_p = refine_crossing(po, d, prev_s, prev, s, w, iso, L);
          hit_L = L;
          break;
        }
        prev = w;
        prev_s = s;
        have_prev = true;
      }
      j += 1.0;
    }
  }
  if (MODE == SOKUDO_MODE_ISO && hit_L >= 0) {
    vec3 base = tf(F.clip_hi.w).rgb;
    acc = SHADE != 0 ? shade(base, surface_normal(hit_p, hit_L, d).xyz, d) : base;
    alpha = 1.0;
  }
  vec4 result;
  if (MODE == SOKUDO_MODE_MIP) {
    float g = round(255.0 * clamp(mx, 0.0, 1.0)) / 255.0;
    result = vec4(vec3(g) + (1.0 - g) * surface.rgb, 1.0);
  } else {
    acc = clamp(acc, 0.0, 1.0);
    result = vec4(acc + (1.0 - alpha) * surface.a * surface.rgb, alpha + (1.0 - alpha) * surface.a);
  }
  imageStore(out_image, ivec2(px), result);
}
