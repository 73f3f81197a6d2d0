// Per-brick visibility: which bricks the current view needs, and which the ray marcher may skip.
//  - BrickTable: per (time step, level) brick the directory's min/max dilated by the 26
//    neighbours (the values trilinear samples inside the brick can reach) and whether the
//    brick is uniform (constant, and so are all neighbours, with the same value): uniform bricks
//    live in the page table, never in a slot.
//  - skip flags: transparent under the transfer function over the dilated range (dvr), dilated
//    max at or below the window's LO (mip), iso value outside the dilated range (iso).
//  - select(): frustum (the image's ray bundle), clip box and LOD by projected voxel size in
//    pixels, traversing coarse to fine; the result is ordered coarse first, then near first.
#pragma once

#include <cstdint>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "player/camera.h"
#include "player/residency.h"
#include "player/transfer_function.h"

namespace sokudo {

struct LevelLayout {
  uint32_t grid[3];
  uint64_t dims[3];
  uint32_t first;  // first page-table entry of the level
};

struct BrickInfo {
  float dmin, dmax;  // physical, dilated by the neighbours
  float omin, omax;  // physical, the brick's own voxels
  float value;       // physical, constant bricks
  bool uniform;      // constant with equal neighbours: no slot needed (atlas)
  bool uniform2;     // uniform, and so are all neighbours: no pages needed (sparse)
};

class BrickTable {
 public:
  BrickTable(const VolumeView& v, uint32_t t);
  uint32_t time() const { return t_; }
  const std::vector<LevelLayout>& levels() const { return levels_; }
  uint32_t entries() const { return uint32_t(info_.size()); }
  const BrickInfo& info(uint32_t entry) const { return info_[entry]; }
  BrickKey key(uint32_t entry) const;
  void brick_coords(uint32_t entry, uint32_t out[3]) const;
  // Entries of the (up to 26) neighbours of an entry within its level.
  void neighbours(uint32_t entry, std::vector<uint32_t>& out) const;
  // Bricks that need a slot: not uniform (atlas), or not uniform2 (contiguous, sparse).
  uint64_t slot_bricks(bool contiguous) const { return slot_bricks_[contiguous ? 1 : 0]; }
  // The entry of the brick one level coarser that holds this brick's region; kNoParent at the top.
  static constexpr uint32_t kNoParent = 0xffffffffu;
  uint32_t parent(uint32_t entry) const { return parent_[entry]; }

 private:
  void link_parents();

  uint32_t t_;
  uint64_t slot_bricks_[2] = {0, 0};
  std::vector<LevelLayout> levels_;
  std::vector<BrickInfo> info_;
  std::vector<uint32_t> parent_;
};

struct SkipRule {
  int mode = 0;           // SOKUDO_MODE_*
  double lo = 0, hi = 1;  // window, physical
  double iso = 0.5;       // physical
  const TransferFunction* tf = nullptr;
  bool enabled = true;
};
// Whether no value in [lo, hi] (physical) can change a ray under the rule (false when disabled).
bool range_clear(const SkipRule& rule, double lo, double hi);
// One flag per entry: 1 when no sample inside the brick can contribute.
std::vector<uint8_t> skip_flags(const BrickTable& table, const SkipRule& rule);

// Per entry with a skip flag: how many levels up the skipped region reaches, i.e. the largest k
// (at most 15) such that every brick of the entry's level under its level-(L + k) ancestor is
// skipped, so a ray may leap over that ancestor's whole box. 0 where the flag is not set.
std::vector<uint8_t> skip_reach(const BrickTable& table, const std::vector<uint8_t>& skip);

// Per level, the box (level-0 voxels) outside which no sample of that level can contribute; empty
// (lo > hi) where none can. It holds every brick whose own range is not clear, and of the other
// bricks not skipped the one-voxel band along each neighbour whose range joined with the brick's
// is not clear: a trilinear sample reads one voxel of its brick and others within one voxel, so
// a sample farther than that from every such neighbour only mixes values whose hull is clear. So
// the box does not grow by a whole (coarse) brick around the content, as the skip flags' dilated
// ranges do. A ray sampling levels 0..L meets nothing outside the union of the first L + 1.
struct Box {
  glm::dvec3 lo{1e30}, hi{-1e30};
};
std::vector<Box> content_boxes(const BrickTable& table, const std::vector<uint8_t>& skip, const SkipRule& rule);

struct ViewQuery {
  RaySetup rays;
  uint32_t width = 1, height = 1;
  double clip_lo[3] = {0, 0, 0}, clip_hi[3] = {1e30, 1e30, 1e30};
  double lod_bias = 0;
};
// Level the ray marcher uses at distance t along a ray (same formula as lod_at in the shader).
int lod_at(const ViewQuery& q, double t, int levels);
// Entries the view needs resident (not uniform, not skipped), coarse first then near first.
std::vector<uint32_t> select_visible(const BrickTable& table, const std::vector<uint8_t>& skip, const ViewQuery& q);
// A contiguous residency (sparse) filters near a brick face from the neighbour's texels in the
// same image: the neighbours of `visible` that are not uniform2 and lie within one voxel of the
// view (and the clip box), so their texels can be read; skipped, uniform and other-level
// neighbours included. Not in `visible`, each once.
std::vector<uint32_t> filter_support(const BrickTable& table, const std::vector<uint32_t>& visible, const ViewQuery& q);

}  // namespace sokudo
