#include "tests/support/archive_surgery.h"

#include <cassert>
#include <cstring>
#include <string>

#include "formats/archive/checksum.h"
#include "tests/support/test_support.h"

namespace sokudo::test {

sok::FileHeader ArchiveBytes::header() const {
  sok::FileHeader h;
  assert(bytes.size() >= sizeof h);
  std::memcpy(&h, bytes.data(), sizeof h);
  return h;
}

uint64_t ArchiveBytes::section_record_offset(uint32_t i) const {
  const auto h = header();
  return h.toc_offset + uint64_t(h.object_count) * sizeof(sok::ObjectRecord) + uint64_t(i) * sizeof(sok::SectionRecord);
}

sok::SectionRecord ArchiveBytes::section(uint32_t i) const {
  sok::SectionRecord s;
  std::memcpy(&s, bytes.data() + section_record_offset(i), sizeof s);
  return s;
}

void ArchiveBytes::set_section(uint32_t i, const sok::SectionRecord& s) {
  std::memcpy(bytes.data() + section_record_offset(i), &s, sizeof s);
}

sok::BrickEntry ArchiveBytes::brick(uint32_t sec, uint64_t index) const {
  const auto s = section(sec);
  sok::BrickEntry e;
  std::memcpy(&e, bytes.data() + s.offset + index * sizeof e, sizeof e);
  return e;
}

void ArchiveBytes::set_brick(uint32_t sec, uint64_t index, const sok::BrickEntry& e) {
  const auto s = section(sec);
  std::memcpy(bytes.data() + s.offset + index * sizeof e, &e, sizeof e);
}

std::vector<uint32_t> ArchiveBytes::sections_of_type(uint32_t type) const {
  std::vector<uint32_t> out;
  for (uint32_t i = 0; i < header().section_count; ++i) {
    if (section(i).type == type) out.push_back(i);
  }
  return out;
}

void ArchiveBytes::rehash() {
  auto h = header();
  for (uint32_t i = 0; i < h.section_count; ++i) {
    auto s = section(i);
    if (s.offset <= bytes.size() && s.size <= bytes.size() - s.offset) {
      s.checksum = checksum64(bytes.data() + s.offset, size_t(s.size));
      set_section(i, s);
    }
  }
  h.toc_checksum = checksum64(bytes.data() + h.toc_offset, size_t(h.toc_size));
  h.header_checksum = 0;
  h.header_checksum = checksum64(&h, sizeof h);
  std::memcpy(bytes.data(), &h, sizeof h);
}

ArchiveBytes load_archive(const std::string& path) { return {read_file(path)}; }

void save_archive(const std::string& path, const ArchiveBytes& a) { write_file(path, a.bytes.data(), a.bytes.size()); }

}  // namespace sokudo::test
