// Deliberate damage to .sok archives for the hardening tests: read the records of an archive's
// bytes, change them, and recompute the checksums that would otherwise catch the change, so a
// test reaches the structural check it means to test.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"

namespace sokudo::test {

struct ArchiveBytes {
  std::vector<unsigned char> bytes;
  sok::FileHeader header() const;
  sok::SectionRecord section(uint32_t i) const;
  void set_section(uint32_t i, const sok::SectionRecord& s);
  uint64_t section_record_offset(uint32_t i) const;  // where record i lies in the file
  // Brick entry `index` of the directory in section `section`.
  sok::BrickEntry brick(uint32_t section, uint64_t index) const;
  void set_brick(uint32_t section, uint64_t index, const sok::BrickEntry& e);
  // Record `index` of a section holding fixed-size records of type T (mesh pages, meshlets).
  template <typename T>
  T record(uint32_t section, uint64_t index) const {
    T r;
    std::memcpy(&r, bytes.data() + this->section(section).offset + index * sizeof r, sizeof r);
    return r;
  }
  template <typename T>
  void set_record(uint32_t section, uint64_t index, const T& r) {
    std::memcpy(bytes.data() + this->section(section).offset + index * sizeof r, &r, sizeof r);
  }
  // Sections of a type, in file order.
  std::vector<uint32_t> sections_of_type(uint32_t type) const;
  // Recomputes section checksums, then the table of contents' and the header's.
  void rehash();
};

ArchiveBytes load_archive(const std::string& path);
void save_archive(const std::string& path, const ArchiveBytes& a);

}  // namespace sokudo::test
