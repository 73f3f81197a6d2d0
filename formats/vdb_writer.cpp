// OpenVDB writer (being written).
#include "formats/volume_writer.h"

namespace sokudo {
Status write_vdb_volume(const VolumeWriteRequest& q) {
  return error(ErrorCode::kUnsupported, q.path + ": OpenVDB output is not built yet");
}
}  // namespace sokudo
