#include "formats/archive/directory_builder.h"

#include <cstring>

namespace sokudo {

namespace {

bool same_bytes(const sok::BrickEntry& a, const sok::BrickEntry& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

DirectoryBuilder::DirectoryBuilder(const uint64_t level_dims[3], const sok::BrickEntry& absent)
    : g_(PageGrid::of(level_dims)), absent_(absent) {
  absent_.extent[0] = absent_.extent[1] = absent_.extent[2] = 0;
  table_.assign(size_t(g_.page_count()), sok::kAbsentPage);
}

sok::BrickEntry DirectoryBuilder::operator[](uint64_t index) const {
  uint64_t bx, by, bz;
  g_.coords(index, bx, by, bz);
  const uint32_t page = table_[g_.page_of(bx, by, bz)];
  if (page == sok::kAbsentPage) return g_.absent_at(absent_, bx, by, bz);
  return pages_[page][PageGrid::slot_of(bx, by, bz)];
}

// A new page holds the absent entry at every brick of the grid, zeros outside it.
sok::BrickEntry* DirectoryBuilder::page_for(uint64_t bx, uint64_t by, uint64_t bz) {
  const uint64_t p = g_.page_of(bx, by, bz);
  if (table_[p] == sok::kAbsentPage) {
    auto page = std::make_unique<sok::BrickEntry[]>(sok::kPageEntries);  // value-initialised: zeros
    sok::BrickEntry* raw = page.get();
    auto fill = [&](uint64_t i, sok::BrickEntry& slot) {
      uint64_t x, y, z;
      g_.coords(i, x, y, z);
      slot = g_.absent_at(absent_, x, y, z);
    };
    g_.visit_page(p, raw, fill);
    table_[p] = uint32_t(pages_.size());
    pages_.push_back(std::move(page));
  }
  return pages_[table_[p]].get();
}

void DirectoryBuilder::set(uint64_t index, const sok::BrickEntry& e) {
  uint64_t bx, by, bz;
  g_.coords(index, bx, by, bz);
  if (table_[g_.page_of(bx, by, bz)] == sok::kAbsentPage && same_bytes(e, g_.absent_at(absent_, bx, by, bz))) return;
  page_for(bx, by, bz)[PageGrid::slot_of(bx, by, bz)] = e;
}

uint64_t DirectoryBuilder::memory_bytes() const {
  return table_.size() * sizeof(uint32_t) + pages_.size() * sok::kPageEntries * sizeof(sok::BrickEntry);
}

uint64_t DirectoryBuilder::absent_bricks() const {
  uint64_t n = size();
  for (uint64_t p = 0; p < table_.size(); ++p)
    if (table_[p] != sok::kAbsentPage) n -= g_.bricks_on_page(p);
  return n;
}

bool DirectoryBuilder::writes_paged(DirectoryLayout layout) const {
  if (layout != DirectoryLayout::kAuto) return layout == DirectoryLayout::kPaged;
  const uint64_t paged =
      table_.size() * sizeof(uint32_t) + (1 + pages_.size() * sok::kPageEntries) * sizeof(sok::BrickEntry);
  return paged < size() * sizeof(sok::BrickEntry);
}

Result<uint32_t> DirectoryBuilder::write(ArchiveWriter& w, DirectoryLayout layout) const {
  if (!writes_paged(layout)) {
    std::vector<sok::BrickEntry> dense(static_cast<size_t>(size()));
    for (uint64_t i = 0; i < dense.size(); ++i) dense[i] = (*this)[i];
    return w.add_section(uint32_t(sok::SectionType::kBrickDirectory), dense.data(), dense.size(),
                         sizeof(sok::BrickEntry));
  }
  // Stored pages in table order, renumbered so the file's page indices follow the table.
  std::vector<uint32_t> table(table_.size(), sok::kAbsentPage);
  std::vector<std::span<const unsigned char>> parts;
  parts.emplace_back(reinterpret_cast<const unsigned char*>(&absent_), sizeof absent_);
  uint32_t next = 0;
  for (size_t p = 0; p < table_.size(); ++p) {
    if (table_[p] == sok::kAbsentPage) continue;
    table[p] = next++;
    parts.emplace_back(reinterpret_cast<const unsigned char*>(pages_[table_[p]].get()),
                       sok::kPageEntries * sizeof(sok::BrickEntry));
  }
  auto sec = w.add_section(uint32_t(sok::SectionType::kBrickPageTable), table.data(), table.size(), sizeof(uint32_t));
  if (!sec) return sec;
  auto pages = w.add_section_parts(uint32_t(sok::SectionType::kBrickPages), parts,
                                   1 + uint64_t(next) * sok::kPageEntries, sizeof(sok::BrickEntry));
  if (!pages) return pages.status();
  return *sec;
}

}  // namespace sokudo
