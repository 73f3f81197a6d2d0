// BrickDirectory: the brick entries of one (time step, level), read in place from a mapped archive.
// Two layouts (formats/archive/archive_format.md "Brick directory"): dense, one BrickEntry per
// brick; or paged (1.3), the bricks cut into pages of 16 x 16 x 16, only the pages that hold a
// brick unlike the level's absent entry stored, and a page table per level. Both read the same
// way: entry(i) by value, whatever the layout. DirectoryBuilder (formats/archive/directory_builder.h)
// is the writing half.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>

#include "formats/archive/archive_format.h"

namespace sokudo {

// The page geometry both halves share.
struct PageGrid {
  uint64_t dims[3] = {};   // the level's voxels
  uint64_t grid[3] = {};   // bricks per axis
  uint64_t pages[3] = {};  // pages per axis
  static PageGrid of(const uint64_t level_dims[3]);
  uint64_t bricks() const { return grid[0] * grid[1] * grid[2]; }
  uint64_t page_count() const { return pages[0] * pages[1] * pages[2]; }
  void coords(uint64_t index, uint64_t& bx, uint64_t& by, uint64_t& bz) const {
    bx = index % grid[0];
    by = index / grid[0] % grid[1];
    bz = index / (grid[0] * grid[1]);
  }
  uint64_t page_of(uint64_t bx, uint64_t by, uint64_t bz) const {
    const uint64_t s = sok::kPageBricks;
    return bx / s + pages[0] * (by / s + pages[1] * (bz / s));
  }
  static uint64_t slot_of(uint64_t bx, uint64_t by, uint64_t bz) {
    const uint64_t s = sok::kPageBricks;
    return bx % s + s * (by % s + s * (bz % s));
  }
  // The absent entry as brick (bx, by, bz): its true extent, and `occupied` resolved.
  sok::BrickEntry absent_at(const sok::BrickEntry& absent, uint64_t bx, uint64_t by, uint64_t bz) const;
  // Bricks of the grid on page p.
  uint64_t bricks_on_page(uint64_t p) const;
  // Calls fn(index, page[slot]) for every brick of the grid on page p, in directory order.
  template <typename Entry, typename Fn>
  void visit_page(uint64_t p, Entry* page, Fn& fn) const {
    const uint64_t s = sok::kPageBricks, px = p % pages[0], py = p / pages[0] % pages[1],
                   pz = p / (pages[0] * pages[1]);
    for (uint64_t z = pz * s; z < std::min(grid[2], (pz + 1) * s); ++z)
      for (uint64_t y = py * s; y < std::min(grid[1], (py + 1) * s); ++y)
        for (uint64_t x = px * s; x < std::min(grid[0], (px + 1) * s); ++x)
          fn(x + grid[0] * (y + grid[1] * z), page[slot_of(x, y, z)]);
  }
};

class BrickDirectory {
 public:
  BrickDirectory() = default;
  static BrickDirectory dense(std::span<const sok::BrickEntry> entries, const PageGrid& g);
  // pages: the absent entry, then 4096 entries per stored page.
  static BrickDirectory paged(std::span<const uint32_t> table, std::span<const sok::BrickEntry> pages,
                              const PageGrid& g);

  bool is_paged() const { return paged_; }
  uint64_t size() const { return g_.bricks(); }
  const PageGrid& grid() const { return g_; }
  sok::BrickEntry operator[](uint64_t index) const;
  // The entry every brick on an absent page has (extent and occupied resolved per brick).
  const sok::BrickEntry& absent() const;
  std::span<const uint32_t> page_table() const { return table_; }
  uint64_t stored_pages() const { return paged_ ? (pages_.size() - 1) / sok::kPageEntries : 0; }
  // Bricks on absent pages (0 for a dense directory).
  uint64_t absent_bricks() const;

  // Calls fn(index, entry) for every brick whose entry is listed (every brick of a dense
  // directory; the bricks of stored pages of a paged one), in directory order within each page.
  template <typename Fn>
  void for_each_listed(Fn&& fn) const {
    if (!paged_) {
      for (uint64_t i = 0; i < dense_.size(); ++i) fn(i, dense_[i]);
      return;
    }
    for (uint64_t p = 0; p < table_.size(); ++p)
      if (table_[p] != sok::kAbsentPage)
        g_.visit_page(p, pages_.data() + 1 + uint64_t(table_[p]) * sok::kPageEntries, fn);
  }

 private:
  bool paged_ = false;
  PageGrid g_;
  std::span<const sok::BrickEntry> dense_;
  std::span<const uint32_t> table_;
  std::span<const sok::BrickEntry> pages_;
};

// The level record's empty / constant / stored counts and stored bytes, from a directory of
// either kind (BrickDirectory, DirectoryBuilder).
template <typename Directory>
void count_states(const Directory& d, sok::LevelRecord& L) {
  L.empty_count = L.constant_count = L.stored_count = L.stored_bytes = 0;
  auto add = [&](const sok::BrickEntry& e, uint64_t n) {
    if (e.state == uint8_t(sok::BrickState::kEmpty))
      L.empty_count += n;
    else if (e.state == uint8_t(sok::BrickState::kConstant))
      L.constant_count += n;
    else {
      L.stored_count += n;
      L.stored_bytes += n * e.stored_size;
    }
  };
  d.for_each_listed([&](uint64_t, const sok::BrickEntry& e) { add(e, 1); });
  if (const uint64_t n = d.absent_bricks()) add(d.absent(), n);
}

}  // namespace sokudo
