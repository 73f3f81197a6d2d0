// sokudo extract for mesh objects: triangles back to .ply or .obj.
#pragma once

#include "formats/archive/archive_reader.h"
#include "tools/commands.h"

namespace sokudo {
int extract_mesh(const Archive& archive, size_t object, const ExtractCommand& cmd);
}  // namespace sokudo
