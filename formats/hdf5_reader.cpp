// HDF5 volume reader (being written).
#include "formats/volume_readers_builtin.h"

namespace sokudo {

bool probe_hdf5(const unsigned char*, size_t) { return false; }

Result<std::unique_ptr<VolumeReader>> open_hdf5_volume(const PathList& paths, const ReaderOptions&) {
  return error(ErrorCode::kUnsupported, (paths.empty() ? std::string("input") : paths[0]) + ": HDF5 input is not built yet");
}

}  // namespace sokudo
