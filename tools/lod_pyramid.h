// LOD pyramid: level k+1 voxel (x, y, z) is the mean or the max of the level-k voxels
// (2x..2x+1, 2y..2y+1, 2z..2z+1) that exist (odd dims: the last voxel has fewer children).
// Values are reduced in double and stored with the stored type's rounding (half to even for
// integers); NaN children are ignored (all NaN gives NaN).
//
// LodCascade builds every level in the same pass over the input: each level keeps one layer
// (32 z-slices) of its own; a full layer of level k halves into 16 slices of level k+1, and a
// level emits its layer to the caller when it holds 32 slices or the volume ends. Memory is one
// layer per level, about 1/3 of a level-0 layer in all above level 0.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/dtype.h"

namespace sokudo {

// Reduces nz_in slices (nx x ny) to ceil(nz_in/2) slices of ceil(nx/2) x ceil(ny/2).
void reduce_slices(DType t, sok::LodFilter filter, const void* in, uint64_t nx, uint64_t ny, uint32_t nz_in, void* out);

class LodCascade {
 public:
  // emit(level, z0, depth, data): a complete layer of `level` (>= 1) starting at slice z0.
  using Emit = std::function<void(uint32_t level, uint64_t z0, uint32_t depth, const void* data)>;

  LodCascade(DType t, sok::LodFilter filter, const uint64_t dims0[3], uint32_t levels, Emit emit);
  // Feeds a layer of level `level` (starting at z0, depth slices); called by the owner for
  // level 0 and by the cascade itself for the levels above.
  void push(uint32_t level, uint64_t z0, uint32_t depth, const void* data);
  // Largest number of bytes the cascade holds.
  uint64_t bytes_held() const;

 private:
  struct Level {
    uint64_t dims[3];
    std::vector<unsigned char> layer;  // 32 slices
    uint32_t filled = 0;               // slices in layer
    uint64_t z0 = 0;                   // first slice of layer
  };
  DType t_;
  sok::LodFilter filter_;
  std::vector<Level> levels_;
  Emit emit_;
  std::vector<unsigned char> scratch_;
};

// Level dims: ceil(dims / 2^level).
void level_dims(const uint64_t dims0[3], uint32_t level, uint64_t out[3]);
// Levels down to the first that fits in one brick.
uint32_t level_count(const uint64_t dims0[3]);

}  // namespace sokudo
