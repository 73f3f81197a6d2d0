// Mesh extraction (being written).
#include "tools/mesh_extract.h"

namespace sokudo {
int extract_mesh(const Archive& archive, size_t, const ExtractCommand&) {
  print_error(error(ErrorCode::kUnsupported, archive.where("mesh extraction is not built yet")));
  return kExitInput;
}
}  // namespace sokudo
