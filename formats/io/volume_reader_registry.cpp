// The table of built-in volume readers and the picking rule (forced name, magic, extension).
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "formats/io/volume_readers_builtin.h"

namespace sokudo {

const std::vector<VolumeReaderEntry>& volume_readers() {
  static const std::vector<VolumeReaderEntry> table = {
      {"hdf5", {".h5", ".hdf5", ".hdf", ".nxs", ".mnc", ".cxi"}, probe_hdf5, open_hdf5_volume},
      {"nifti", {".nii", ".nii.gz", ".hdr"}, probe_nifti, open_nifti_volume},
      {"tiff", {".tif", ".tiff"}, probe_tiff, open_tiff_volume},
      {"vdb", {".vdb"}, probe_vdb, open_vdb_volume},
      {"zarr", {".zarr"}, nullptr, open_zarr_volume},
      {"raw", {".raw", ".bin", ".dat", ".vol"}, nullptr, open_raw_volume},
  };
  return table;
}

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

Result<std::unique_ptr<VolumeReader>> open_as_read(const std::vector<std::string>& paths,
                                                   const ReaderOptions& options) {
  if (paths.empty()) return error(ErrorCode::kInvalidArgument, "no input given");
  const auto& table = volume_readers();
  if (!options.format.empty()) {
    for (const auto& e : table) {
      if (options.format == e.name) return e.open(paths, options);
    }
    return error(ErrorCode::kInvalidArgument, "unknown input format '" + options.format + "'");
  }
  if (options.raw_dims || options.raw_dtype) return open_raw_volume(paths, options);
  const std::string& first = paths[0];
  std::vector<std::string> expanded;
  // A directory (TIFF stack) or a glob goes to the TIFF reader, which expands it.
  // A name with glob characters that exists as a file is that file.
  struct stat st {};
  const bool pattern = first.find_first_of("*?[") != std::string::npos && stat(first.c_str(), &st) != 0;
  if (paths.size() == 1 &&
      (is_zarr_store(first) || (is_directory(first) && lower(first).find(".zarr") != std::string::npos)))
    return open_zarr_volume(paths, options);
  if (paths.size() > 1 || pattern || is_directory(first)) {
    return open_tiff_volume(paths, options);
  }
  unsigned char head[512] = {};
  size_t n = 0;
  if (FILE* f = std::fopen(first.c_str(), "rb")) {
    n = std::fread(head, 1, sizeof head, f);
    std::fclose(f);
  } else {
    return error(ErrorCode::kNotFound, first + ": cannot open: " + std::strerror(errno));
  }
  for (const auto& e : table) {
    if (e.probe && e.probe(head, n)) return e.open(paths, options);
  }
  const std::string name = lower(first);
  for (const auto& e : table) {
    for (const auto& ext : e.extensions) {
      if (name.ends_with(ext)) {
        if (std::string(e.name) == "raw") {
          return error(ErrorCode::kInvalidArgument, first + ": raw input needs --dims and --dtype");
        }
        return e.open(paths, options);
      }
    }
  }
  return error(ErrorCode::kUnsupported,
               first +
                   ": unknown input format (not HDF5, NIfTI, TIFF or OpenVDB by its first bytes or "
                   "extension); for raw voxels give --dims and --dtype");
}

}  // namespace

Result<std::unique_ptr<VolumeReader>> open_volume(const std::vector<std::string>& paths, const ReaderOptions& options) {
  auto r = open_as_read(paths, options);
  if (!r) return r.status();
  // The readers' info is theirs to fill; the checks every format shares happen here, on a copy
  // the override wrapper owns when the file's values needed mending.
  VolumeInfo checked = (*r)->info();
  keep_valid_geometry(checked, paths.size() == 1 ? paths[0] : paths[0] + " (and the rest of the stack)");
  if (checked.warnings.size() == (*r)->info().warnings.size() && !options.geometry.any()) return r;
  return with_geometry(std::move(r.value()), options.geometry, checked);
}

Result<uint64_t> checked_volume_bytes(const std::array<uint64_t, 3>& dims, uint64_t nz, size_t elem_size,
                                      const std::string& what) {
  uint64_t v = elem_size;
  for (uint64_t f : {dims[0], dims[1], nz}) {
    if (f != 0 && v > UINT64_MAX / f) {
      return error(ErrorCode::kOutOfRange, what + ": dims " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) +
                                               "x" + std::to_string(nz) + " x " + std::to_string(elem_size) +
                                               " bytes overflow 64 bits");
    }
    v *= f;
  }
  return v;
}

}  // namespace sokudo
