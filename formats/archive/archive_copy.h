// Copies every object of an open archive into a new ArchiveWriter (sokudo mesh/volume --append),
// re-appending payloads and relocating the offsets that point at them.
#pragma once

#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"

namespace sokudo {
Status copy_archive_objects(const Archive& from, ArchiveWriter& to);
}  // namespace sokudo
