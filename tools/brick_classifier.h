// Brick cutting and classification: copies one 64x32x32 brick out of a layer of z-slices
// (clamping to the edge beyond the volume), measures its statistics and decides its state:
//   empty    every voxel's physical value lies in the empty band [lo, hi] (never if one is outside)
//   constant every voxel has the same stored bits (payload-free)
//   stored   otherwise
// Statistics (min, max, mean, occupied) are physical and over the brick's true extent only;
// non-finite values are excluded (a brick with none finite has min = max = mean = NaN).
#pragma once

#include <cstdint>

#include "formats/archive/archive_format.h"
#include "formats/archive/dtype.h"

namespace sokudo {

struct EmptyBand {
  bool enabled = false;
  double lo = 0, hi = 0;  // physical, inclusive
};

// A layer: `depth` z-slices of a level, each dims_x * dims_y voxels of `dtype`, x fastest.
struct LayerView {
  const void* data = nullptr;
  DType dtype = DType::kU8;
  uint64_t dims_x = 0, dims_y = 0;
  uint32_t depth = 0;
};

// Copies brick (bx, by) of the layer into dst (kBrickVoxels elements) with clamp-to-edge
// padding, and fills extent.
void cut_brick(const LayerView& layer, uint64_t bx, uint64_t by, void* dst, uint16_t extent[3]);

struct BrickStats {
  sok::BrickState state = sok::BrickState::kStored;
  double min = 0, max = 0, mean = 0;
  uint32_t occupied = 0;
  uint64_t constant_bits = 0;
  double sum_for_fill = 0;  // sum of physical values (empty bricks feed the fill value)
  uint64_t count_for_fill = 0;
};

BrickStats classify_brick(const void* brick, DType stored, const uint16_t extent[3], double scale, double offset,
                          const EmptyBand& band);

}  // namespace sokudo
