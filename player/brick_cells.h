// Cells: the ranges rays use to leap over empty space finer than a brick. A brick's slot block
// (with its 1-voxel apron) is cut into 8x8x8-voxel cells; each cell's range is the min and max
// over the cell and the voxel around it, i.e. every value a trilinear sample taken inside the
// cell can read, so a cell whose range cannot contribute (dvr: transparent; mip: below the ray's
// maximum; iso: on one side of the surface) is skipped without changing the picture.
#pragma once

#include <cstdint>
#include <vector>

namespace sokudo {

// block: SOKUDO_SLOT_X x _Y x _Z 16-bit unorm voxels, x fastest. Returns the slot's record
// (SOKUDO_CELL_RECORD): the cells' packed ranges (min | max << 16), x fastest, then the brick's.
std::vector<uint32_t> brick_cell_ranges(const uint16_t* block);

}  // namespace sokudo
