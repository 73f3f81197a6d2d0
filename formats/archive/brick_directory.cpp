#include "formats/archive/brick_directory.h"

#include <cassert>

namespace sokudo {

PageGrid PageGrid::of(const uint64_t level_dims[3]) {
  PageGrid g;
  const uint64_t B[3] = {sok::kBrickX, sok::kBrickY, sok::kBrickZ};
  for (int a = 0; a < 3; ++a) {
    g.dims[a] = level_dims[a];
    g.grid[a] = (level_dims[a] + B[a] - 1) / B[a];
    g.pages[a] = (g.grid[a] + sok::kPageBricks - 1) / sok::kPageBricks;
  }
  return g;
}

sok::BrickEntry PageGrid::absent_at(const sok::BrickEntry& absent, uint64_t bx, uint64_t by, uint64_t bz) const {
  sok::BrickEntry e = absent;
  const uint64_t at[3] = {bx, by, bz}, B[3] = {sok::kBrickX, sok::kBrickY, sok::kBrickZ};
  uint64_t voxels = 1;
  for (int a = 0; a < 3; ++a) {
    e.extent[a] = uint16_t(std::min(B[a], dims[a] - at[a] * B[a]));
    voxels *= e.extent[a];
  }
  e.occupied = absent.occupied == sok::kOccupiedAll ? uint32_t(voxels) : 0;
  return e;
}

BrickDirectory BrickDirectory::dense(std::span<const sok::BrickEntry> entries, const PageGrid& g) {
  BrickDirectory d;
  d.g_ = g;
  d.dense_ = entries;
  return d;
}

BrickDirectory BrickDirectory::paged(std::span<const uint32_t> table, std::span<const sok::BrickEntry> pages,
                                     const PageGrid& g) {
  BrickDirectory d;
  d.paged_ = true;
  d.g_ = g;
  d.table_ = table;
  d.pages_ = pages;
  return d;
}

sok::BrickEntry BrickDirectory::operator[](uint64_t index) const {
  assert(index < size());
  if (!paged_) return dense_[index];
  uint64_t bx, by, bz;
  g_.coords(index, bx, by, bz);
  const uint32_t page = table_[g_.page_of(bx, by, bz)];
  if (page == sok::kAbsentPage) return g_.absent_at(pages_[0], bx, by, bz);
  return pages_[1 + uint64_t(page) * sok::kPageEntries + PageGrid::slot_of(bx, by, bz)];
}

const sok::BrickEntry& BrickDirectory::absent() const {
  static const sok::BrickEntry none{};
  return paged_ ? pages_[0] : none;
}

uint64_t PageGrid::bricks_on_page(uint64_t p) const {
  const uint64_t at[3] = {p % pages[0], p / pages[0] % pages[1], p / (pages[0] * pages[1])};
  uint64_t n = 1;
  for (int a = 0; a < 3; ++a) n *= std::min(grid[a], (at[a] + 1) * sok::kPageBricks) - at[a] * sok::kPageBricks;
  return n;
}

uint64_t BrickDirectory::absent_bricks() const {
  if (!paged_) return 0;
  uint64_t n = size();
  for (uint64_t p = 0; p < table_.size(); ++p)
    if (table_[p] != sok::kAbsentPage) n -= g_.bricks_on_page(p);
  return n;
}

}  // namespace sokudo
