#include "formats/archive/archive_copy.h"

#include <cstring>
#include <vector>

#include "formats/archive/mesh_format.h"

namespace sokudo {

Status copy_archive_objects(const Archive& from, ArchiveWriter& to) {
  for (size_t o = 0; o < from.object_count(); ++o) {
    const auto& rec = from.object(o);
    // Payloads first: relocated copies of the sections that point at payloads.
    std::vector<std::vector<unsigned char>> tables(rec.section_count);
    for (uint32_t i = 0; i < rec.section_count; ++i) {
      const uint32_t s = rec.first_section + i;
      const auto bytes = from.section_bytes(s);
      tables[i].assign(bytes.begin(), bytes.end());
      const auto& sec = from.sections()[s];
      if (sec.type == uint32_t(sok::SectionType::kBrickDirectory) ||
          sec.type == uint32_t(sok::SectionType::kBrickPages)) {  // the absent entry is never stored
        // Checked here too: the source was opened as an archive, not validated as a volume.
        if (sec.stride != sizeof(sok::BrickEntry) || tables[i].size() / sizeof(sok::BrickEntry) < sec.count) {
          return error(ErrorCode::kFormat, from.where("brick directory section " + std::to_string(s) + " has stride " +
                                                      std::to_string(sec.stride)));
        }
        auto* e = reinterpret_cast<sok::BrickEntry*>(tables[i].data());
        for (uint64_t k = 0; k < sec.count; ++k) {
          if (e[k].state != uint8_t(sok::BrickState::kStored)) continue;
          if (!range_ok(e[k].offset, e[k].stored_size, from.file_size())) {
            return error(ErrorCode::kFormat, from.where("brick " + std::to_string(k) + " of section " +
                                                        std::to_string(s) + ": payload outside the file"));
          }
          auto off = to.append_payload(from.data() + e[k].offset, e[k].stored_size);
          if (!off) return off.status();
          e[k].offset = *off;
        }
      } else {
        SOKUDO_TRY(relocate_mesh_section(from, sec, tables[i], to));
      }
    }
    auto obj = to.add_object(from.object_name(o), sok::ObjectKind(rec.kind), rec.params, sizeof rec.params);
    if (!obj) return obj.status();
    for (uint32_t i = 0; i < rec.section_count; ++i) {
      const auto& sec = from.sections()[rec.first_section + i];
      auto r = to.add_section(sec.type, tables[i].data(), sec.count, sec.stride);
      if (!r) return r.status();
    }
  }
  return Status::ok();
}

}  // namespace sokudo
