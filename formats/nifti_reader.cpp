// NIfTI volume reader (being written).
#include "formats/volume_readers_builtin.h"

namespace sokudo {

bool probe_nifti(const unsigned char*, size_t) { return false; }

Result<std::unique_ptr<VolumeReader>> open_nifti_volume(const PathList& paths, const ReaderOptions&) {
  return error(ErrorCode::kUnsupported, (paths.empty() ? std::string("input") : paths[0]) + ": NIfTI input is not built yet");
}

}  // namespace sokudo
