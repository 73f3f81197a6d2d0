// The mesh object of a .sok archive (being written; see formats/archive_format.md).
#pragma once

#include <vector>

#include "formats/archive_reader.h"
#include "formats/archive_writer.h"

namespace sokudo {

// Re-appends the payloads a mesh section points at into `to` and rewrites `table` (the section's
// bytes) to the new offsets; sections that point at no payload are left as they are.
Status relocate_mesh_section(const Archive& from, const sok::SectionRecord& section,
                             std::vector<unsigned char>& table, ArchiveWriter& to);

}  // namespace sokudo
