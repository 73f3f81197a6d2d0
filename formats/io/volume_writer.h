// Writers of dense volumes for `sokudo extract`: raw, NIfTI-1 (.nii/.nii.gz), OpenVDB (.vdb).
// Each publishes atomically (formats/archive/atomic_file.h): a failed write leaves nothing behind.
//   volume_writers.cpp  raw + the dispatch by extension
//   nifti_writer.cpp    NIfTI-1 through Debian's nifti2 library
//   vdb_writer.cpp      OpenVDB FloatGrid (voxels equal to `background` stay inactive)
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "formats/archive/dtype.h"
#include "formats/archive/status.h"

namespace sokudo {

struct VolumeWriteRequest {
  std::string path;
  std::array<uint64_t, 3> dims{};
  uint32_t timesteps = 1;
  DType dtype = DType::kU8;  // element type of the fetched data
  // physical = value * scl_slope + scl_inter (written as NIfTI scl_slope/scl_inter; raw and
  // vdb writers receive physical values already, with slope 1 and inter 0).
  double scl_slope = 1, scl_inter = 0;
  std::array<double, 3> spacing{1, 1, 1};
  std::array<double, 3> origin{0, 0, 0};
  std::array<double, 9> axes{};  // VolumeParams::axes; all zero: diag(spacing)
  double time_step = 0;
  std::string units;
  std::optional<double> background;  // vdb: inactive value
  // Fills dst (dims[0]*dims[1]*dims[2] elements of dtype, x fastest) with time step t.
  std::function<Status(uint32_t t, void* dst)> fetch;
};

Status write_raw_volume(const VolumeWriteRequest& request);
Status write_nifti_volume(const VolumeWriteRequest& request);
Status write_vdb_volume(const VolumeWriteRequest& request);
// By the path's extension: .nii/.nii.gz -> NIfTI, .vdb -> OpenVDB, anything else raw.
Status write_volume(const VolumeWriteRequest& request);

}  // namespace sokudo
