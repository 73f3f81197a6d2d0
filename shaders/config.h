// Constants shared by the C++ player and the GLSL shaders (both include this file), so the page
// table encoding, the atlas slot layout and the workgroup size can never disagree.
#ifndef SOKUDO_SHADER_CONFIG_H
#define SOKUDO_SHADER_CONFIG_H

// Brick dims (must match formats/archive/archive_format.h kBrickX/Y/Z) and the apron of neighbour voxels
// around each brick in an atlas slot, which makes hardware trilinear filtering seamless.
#define SOKUDO_BRICK_X 64
#define SOKUDO_BRICK_Y 32
#define SOKUDO_BRICK_Z 32
#define SOKUDO_APRON 1
#define SOKUDO_SLOT_X (SOKUDO_BRICK_X + 2 * SOKUDO_APRON)
#define SOKUDO_SLOT_Y (SOKUDO_BRICK_Y + 2 * SOKUDO_APRON)
#define SOKUDO_SLOT_Z (SOKUDO_BRICK_Z + 2 * SOKUDO_APRON)

// Cells: each brick's 8x8x8-voxel blocks, with the min and max over the cell and the one voxel
// around it (what a trilinear sample inside it reads): rays leap over a cell whose values cannot
// contribute. A slot's record: one uint per cell (min in bits 0-15, max in 16-31, 16-bit unorm),
// x fastest, then the same over the whole brick (its voxels and the one around).
#define SOKUDO_CELL 8
#define SOKUDO_CELLS_X (SOKUDO_BRICK_X / SOKUDO_CELL)
#define SOKUDO_CELLS_Y (SOKUDO_BRICK_Y / SOKUDO_CELL)
#define SOKUDO_CELLS_Z (SOKUDO_BRICK_Z / SOKUDO_CELL)
#define SOKUDO_CELLS_PER_BRICK (SOKUDO_CELLS_X * SOKUDO_CELLS_Y * SOKUDO_CELLS_Z)
// Per slot: the cells' ranges, the brick's range, then per cell its dvr runs (player/brick_cells.h,
// cell_runs: 3 bits per octant of ray direction).
#define SOKUDO_CELL_RECORD (2 * SOKUDO_CELLS_PER_BRICK + 1)
#define SOKUDO_CELL_RUNS (SOKUDO_CELLS_PER_BRICK + 1)

#define SOKUDO_MAX_LEVELS 12
#define SOKUDO_LOCAL_X 8
#define SOKUDO_LOCAL_Y 8
#define SOKUDO_LUT_SIZE 256
// The transfer-function texture holds one row of SOKUDO_LUT_SIZE entries per level: row L's alpha
// is already corrected for a sample standing for step * 2^L voxels (no pow in the ray's loop).
#define SOKUDO_LUT_ROWS SOKUDO_MAX_LEVELS

// Page table entry (one uint per brick of every level of the current time step):
//   bits 0-1  state: missing (not resident: rays report it), resident (in a slot / bound pages),
//             constant, coarser (not resident and not coming: no memory for it; rays use the
//             coarser levels without reporting it)
//   bit  2    skip: transparent under the current transfer function, including its neighbours;
//             a skipped resident or constant entry's bits 3-6 say how many levels up the skipped
//             region reaches (every brick of its level under that ancestor is skipped)
//   resident: bits 8-15, 16-23, 24-31 the slot's coordinates in a grid of SOKUDO slots (atlas:
//             the atlas's slots along x and y; sparse: 256 x 256), so no division finds it
//   constant: bits 16-31 value as 16-bit unorm of the value range
//   missing, coarser: where a sample finds the region instead, so every sample costs one lookup
//             whatever is resident: bits 3-6 levels up to the nearest coarser resident brick and
//             bits 8-31 its slot; or bit 7 and bits 16-31 a value (the nearest coarser brick is
//             constant, or no level holds the region: the empty value)
#define SOKUDO_PT_MISSING 0u
#define SOKUDO_PT_RESIDENT 1u
#define SOKUDO_PT_CONSTANT 2u
#define SOKUDO_PT_COARSER 3u
#define SOKUDO_PT_STATE_MASK 3u
#define SOKUDO_PT_SKIP 4u
#define SOKUDO_PT_SLOT_SHIFT 8u
#define SOKUDO_PT_VALUE_SHIFT 16u
#define SOKUDO_PT_UP_SHIFT 3u
#define SOKUDO_PT_UP_MASK 15u
#define SOKUDO_PT_FALLBACK_CONSTANT 0x80u
#define SOKUDO_SPARSE_SLOT_GRID 256u  // slots along x and y of the sparse path's slot grid

#define SOKUDO_MODE_DVR 0
#define SOKUDO_MODE_MIP 1
#define SOKUDO_MODE_ISO 2

// Descriptor bindings of the ray-march pipeline.
#define SOKUDO_BIND_FRAME 0       // uniform FrameParams
#define SOKUDO_BIND_PAGES 1       // storage: page table
#define SOKUDO_BIND_FEEDBACK 2    // storage: [0] reserved, then one flag per page entry: wanted, missing
#define SOKUDO_BIND_LUT 3         // sampler1D transfer function (RGBA)
#define SOKUDO_BIND_OUTPUT 4      // storage image rgba8
#define SOKUDO_BIND_VOLUME 5      // atlas: one sampler3D; sparse: SOKUDO_MAX_LEVELS sampler3D
#define SOKUDO_BIND_MESH_COLOR 6  // mixed scenes: the mesh pass's shaded colour (rgba8 array layer per eye)
#define SOKUDO_BIND_MESH_POS 7    // mixed scenes: its surface position in voxel space, w = 1 where hit
#define SOKUDO_BIND_BRICK_MAX 8   // storage: per page entry, the dilated max as 16-bit unorm (mip skipping)
#define SOKUDO_BIND_CELLS 9       // storage: per slot, SOKUDO_CELL_RECORD cell ranges
#define SOKUDO_BIND_RAYS 10       // storage (read-only) view of the FrameParams buffer: the camera's vectors

// Meshlet rendering (meshlet_*.glsl). Bindings of the cull pass and the draw pipeline (one set).
#define SOKUDO_MESH_BIND_VIEW 0      // uniform MeshView: matrices, eyes, frustum planes per view
#define SOKUDO_MESH_BIND_MESHLETS 1  // storage: MeshletRecord[] as in formats/archive/mesh_format.h (64 B)
#define SOKUDO_MESH_BIND_PAGES 2     // storage: PageInfo[] (decoding rules per page, 64 B)
#define SOKUDO_MESH_BIND_SLOTS 3     // storage: slot of each page, SOKUDO_MESH_NOT_RESIDENT if none
#define SOKUDO_MESH_BIND_POOL 4      // storage: resident pages' decoded bytes, one fixed-size slot each
#define SOKUDO_MESH_BIND_DRAWS 5     // storage: the one indirect draw + triangle counter, then the meshlet list
#define SOKUDO_MESH_NOT_RESIDENT 0xffffffffu
#define SOKUDO_MESH_CULL_LOCAL 64
#define SOKUDO_MESH_TASK_GROUP 32   // meshlets tested per task workgroup (hardware path)
#define SOKUDO_MESH_MESH_GROUP 64   // invocations of a mesh workgroup (one meshlet)
#define SOKUDO_MESH_MAX_VIEWS 2
#define SOKUDO_MESH_PARTS_PALETTE 8
// Bytes before the meshlet list in the draw buffer: VkDrawIndirectCommand + triangles drawn + pad.
#define SOKUDO_MESH_DRAW_HEADER_BYTES 32

#endif
