// DirectoryBuilder: the brick directory of one (time step, level) while it is being written. It
// holds pages of 16 x 16 x 16 entries, and only the pages where some brick differs from the
// level's absent entry (the entry a brick of the input's background gets): its memory follows the
// occupied bricks, not the extent. write() stores it dense or paged (archive_format.md "Brick
// directory"), whichever is smaller unless told; readers read both alike (BrickDirectory).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "formats/archive/archive_writer.h"
#include "formats/archive/brick_directory.h"

namespace sokudo {

enum class DirectoryLayout { kAuto, kDense, kPaged };

class DirectoryBuilder {
 public:
  DirectoryBuilder() = default;
  // `absent` is empty or constant, without payload; its extent is ignored and its `occupied` is
  // 0 or sok::kOccupiedAll.
  DirectoryBuilder(const uint64_t level_dims[3], const sok::BrickEntry& absent);
  DirectoryBuilder(DirectoryBuilder&&) = default;
  DirectoryBuilder& operator=(DirectoryBuilder&&) = default;

  uint64_t size() const { return g_.bricks(); }
  const PageGrid& grid() const { return g_; }
  const sok::BrickEntry& absent() const { return absent_; }
  sok::BrickEntry operator[](uint64_t index) const;
  // Sets brick `index`; a page is allocated the first time one of its bricks differs from the
  // absent entry.
  void set(uint64_t index, const sok::BrickEntry& e);
  uint64_t stored_pages() const { return pages_.size(); }
  uint64_t memory_bytes() const;

  // Calls fn(index, entry) for every brick of an allocated page, as BrickDirectory::for_each_listed.
  template <typename Fn>
  void for_each_listed(Fn&& fn) const {
    for (uint64_t p = 0; p < table_.size(); ++p)
      if (table_[p] != sok::kAbsentPage)
        g_.visit_page(p, static_cast<const sok::BrickEntry*>(pages_[table_[p]].get()), fn);
  }
  // Bricks on pages never allocated.
  uint64_t absent_bricks() const;

  // Appends the directory as one dense section, or a page table and its pages (kAuto: paged when
  // that is smaller). Returns the section the level record points at.
  Result<uint32_t> write(ArchiveWriter& w, DirectoryLayout layout) const;
  bool writes_paged(DirectoryLayout layout) const;

 private:
  sok::BrickEntry* page_for(uint64_t bx, uint64_t by, uint64_t bz);

  PageGrid g_;
  sok::BrickEntry absent_{};
  std::vector<uint32_t> table_;
  std::vector<std::unique_ptr<sok::BrickEntry[]>> pages_;
};

}  // namespace sokudo
