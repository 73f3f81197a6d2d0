#include "formats/archive/file_name.h"

namespace sokudo {

std::string file_stem(const std::string& path, const std::string& fallback) {
  std::string base = path.substr(path.find_last_of('/') + 1);
  bool compound = false;
  for (const char* ext : {".nii.gz", ".ply.gz", ".obj.gz", ".stl.gz"}) {
    const std::string e = ext;
    if (base.size() > e.size() && base.ends_with(e)) {
      base.resize(base.size() - e.size());
      compound = true;
      break;
    }
  }
  if (!compound) {
    const auto dot = base.find_last_of('.');
    if (dot != std::string::npos && dot > 0) base.resize(dot);
  }
  if (base.empty()) base = fallback;
  return base.substr(0, 63);
}

}  // namespace sokudo
