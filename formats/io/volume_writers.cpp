#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

#include "formats/archive/atomic_file.h"
#include "formats/io/volume_writer.h"

namespace sokudo {

Status write_raw_volume(const VolumeWriteRequest& q) {
  TemporaryFile tmp(temporary_name_for(q.path));
  FILE* f = std::fopen(tmp.path().c_str(), "wb");
  if (!f) return error(ErrorCode::kIo, q.path + ": cannot create: " + std::strerror(errno));
  const uint64_t n = q.dims[0] * q.dims[1] * q.dims[2];
  std::vector<unsigned char> buf(size_t(n * dtype_size(q.dtype)));
  for (uint32_t t = 0; t < q.timesteps; ++t) {
    Status s = q.fetch(t, buf.data());
    if (!s.is_ok()) {
      std::fclose(f);
      return s;
    }
    if (std::fwrite(buf.data(), 1, buf.size(), f) != buf.size()) {
      const int err = errno;
      std::fclose(f);
      return error(ErrorCode::kIo, q.path + ": write failed: " + std::strerror(err));
    }
  }
  if (std::fclose(f) != 0) return error(ErrorCode::kIo, q.path + ": write failed: " + std::strerror(errno));
  return tmp.publish(q.path);
}

Status write_volume(const VolumeWriteRequest& q) {
  if (q.path.ends_with(".nii") || q.path.ends_with(".nii.gz")) return write_nifti_volume(q);
  if (q.path.ends_with(".vdb")) return write_vdb_volume(q);
  return write_raw_volume(q);
}

}  // namespace sokudo
