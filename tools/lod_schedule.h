// LodSchedule: the order in which one time step's layers (32 z-slices of one level) are completed,
// and which part of a split conversion completes each one. Pure functions of the dims, the level
// count and the number of parts, so every process of a split conversion computes the same plan
// without talking to the others.
//
// Serial order (tools/volume_converter.cpp, LOD cascade of tools/lod_pyramid.h): level-0 layer L
// is completed, then every coarser layer whose last level-0 layer is L, finest first. Level-k
// layer j covers level-0 layers [j*2^k, (j+1)*2^k) clipped to the volume, so it is completed right
// after level-0 layer fire_point(k, j) = min((j+1)*2^k, n0) - 1.
//
// A split gives part p the contiguous level-0 layers [first_layer(p), first_layer(p+1)); a coarser
// layer belongs to the part of its fire point. A level-k layer's children are level-(k-1) layers
// 2j and 2j+1: the last child always has the same owner as the parent, the first may belong to a
// lower part, which then sends its reduced half up (data only ever flows to higher parts).
// The payload order of the archive is this order, time step by time step, whatever the split.
#pragma once

#include <cstdint>
#include <vector>

namespace sokudo {

struct LayerId {
  uint32_t level = 0;
  uint64_t layer = 0;
  bool operator==(const LayerId&) const = default;
};

class LodSchedule {
 public:
  LodSchedule(const uint64_t dims0[3], uint32_t levels, uint32_t parts);

  uint32_t levels() const { return uint32_t(layers_.size()); }
  uint32_t parts() const { return parts_; }
  uint64_t layers(uint32_t level) const { return layers_[level]; }
  // Voxel dims of a level and its z-depth of layer j.
  const uint64_t* level_dims(uint32_t level) const { return dims_[level].d; }
  uint32_t layer_depth(uint32_t level, uint64_t j) const;
  uint64_t bricks_per_layer(uint32_t level) const;
  uint64_t fire_point(uint32_t level, uint64_t j) const;
  // Level-0 layers of part p: [first_layer(p), first_layer(p + 1)).
  uint64_t first_layer(uint32_t part) const;
  uint32_t owner(uint32_t level, uint64_t j) const;
  // Children of level-k layer j (k >= 1) that exist: 1 or 2.
  uint32_t child_count(uint32_t level, uint64_t j) const;
  // Every layer of one time step in serial completion order.
  const std::vector<LayerId>& order() const { return order_; }

 private:
  struct Dims {
    uint64_t d[3];
  };
  std::vector<Dims> dims_;
  std::vector<uint64_t> layers_;
  uint32_t parts_;
  std::vector<LayerId> order_;
};

}  // namespace sokudo
