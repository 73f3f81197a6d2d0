// Private to formats/: the factories and probes of the built-in readers, one .cpp each:
//   raw_reader.cpp    raw voxels (--dims --dtype --endian --offset)
//   hdf5_reader.cpp   HDF5 (DXchange /exchange/data, MINC2, any 3D/4D dataset), chunk-aligned slabs
//   nifti_reader.cpp  NIfTI-1/2, .nii/.nii.gz, 3D and 4D, scl_slope/scl_inter
//   tiff_reader.cpp   TIFF slice stacks (directory, glob, list) and multi-page TIFF
//   vdb_reader.cpp    OpenVDB float grids, active bounding box, background as empty
//   zarr_reader.cpp   OME-Zarr (v0.4 / v0.5) and bare Zarr v2 / v3 arrays, sharded or not
//     vdb_file_check.cpp  its pre-validation: every length, count and tree node backed by the file
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "formats/io/volume_reader.h"

namespace sokudo {

using PathList = std::vector<std::string>;

Result<std::unique_ptr<VolumeReader>> open_raw_volume(const PathList& paths, const ReaderOptions& options);

bool probe_hdf5(const unsigned char* head, size_t n);
Result<std::unique_ptr<VolumeReader>> open_hdf5_volume(const PathList& paths, const ReaderOptions& options);

bool probe_nifti(const unsigned char* head, size_t n);
Result<std::unique_ptr<VolumeReader>> open_nifti_volume(const PathList& paths, const ReaderOptions& options);

bool probe_tiff(const unsigned char* head, size_t n);
Result<std::unique_ptr<VolumeReader>> open_tiff_volume(const PathList& paths, const ReaderOptions& options);

bool probe_vdb(const unsigned char* head, size_t n);
Result<std::unique_ptr<VolumeReader>> open_vdb_volume(const PathList& paths, const ReaderOptions& options);

// A directory holding zarr.json, .zarray or .zgroup (an OME-Zarr image or a bare Zarr array).
bool is_zarr_store(const std::string& path);
Result<std::unique_ptr<VolumeReader>> open_zarr_volume(const PathList& paths, const ReaderOptions& options);

bool is_directory(const std::string& path);

}  // namespace sokudo
