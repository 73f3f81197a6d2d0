// Mesh objects in `sokudo info` (being written).
#include "tools/archive_summary.h"

namespace sokudo {
Result<nlohmann::ordered_json> summarize_mesh(const Archive& a, size_t object) {
  nlohmann::ordered_json o;
  o["name"] = a.object_name(object);
  o["kind"] = "mesh";
  return o;
}
}  // namespace sokudo
