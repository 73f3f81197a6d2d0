// NIfTI-1 writer (being written).
#include "formats/volume_writer.h"

namespace sokudo {
Status write_nifti_volume(const VolumeWriteRequest& q) {
  return error(ErrorCode::kUnsupported, q.path + ": NIfTI output is not built yet");
}
}  // namespace sokudo
