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
// (SOKUDO_CELL_RECORD): the cells' packed ranges (min | max << 16), x fastest, then the brick's,
// then the runs (0 until cell_runs() sets them for a transfer function).
std::vector<uint32_t> brick_cell_ranges(const uint16_t* block);

// When dvr may leap a range: window units w = unorm / 65535 * scale + offset, transparent at or
// below `below` and at or above `above` (TransferFunction::clear_ends).
struct CellClearRule {
  double scale = 1, offset = 0, below = -1e30, above = 1e30;
};

// Fills a record's runs from its ranges: for each clear cell and each octant o of ray direction
// (o = (dx < 0) | (dy < 0) << 1 | (dz < 0) << 2), the largest k <= 7 such that the (k + 1)^3 cells
// from it towards that octant are all clear and inside the brick, at bits 3o..3o+2. A dvr ray in
// a clear cell leaps that whole box. Clear is decided with a margin, so that a cell clear here is
// clear for the shader's float arithmetic too; cells that are not clear get 0.
void cell_runs(uint32_t* record, const CellClearRule& rule);
// Whether a packed range (min | max << 16, unorm) is clear under `rule`, with that margin.
bool cell_range_clear(uint32_t range, const CellClearRule& rule);

}  // namespace sokudo
