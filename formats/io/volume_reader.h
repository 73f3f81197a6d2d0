// VolumeReader: the one interface every volume input format implements.
//
// Data path: input file -> VolumeReader::read_slab (one slab of z-slices at a time) -> tools/
// (bricker, classifier, pyramid) -> ArchiveWriter. A reader never holds more than the slab it is
// asked for plus its own small caches, so inputs far larger than memory convert.
//
// Adding a format: write formats/<name>_reader.cpp defining a factory and register it in
// formats/io/volume_reader_registry.cpp (extensions + magic-byte probe). Nothing else changes.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "formats/archive/dtype.h"
#include "formats/archive/status.h"
#include "formats/io/volume_geometry.h"

namespace sokudo {

struct VolumeInfo {
  std::array<uint64_t, 3> dims{0, 0, 0};  // x (fastest), y, z
  uint32_t timesteps = 1;
  DType dtype = DType::kU8;                // element type delivered by read_slab, host byte order
  std::array<double, 3> spacing{1, 1, 1};  // physical size of a voxel along x, y, z
  std::array<double, 3> origin{0, 0, 0};   // physical position of voxel (0,0,0)'s corner
  // Voxel-to-world linear map (VolumeParams::axes: column-major, column a = one voxel step along
  // axis a in world); all zero: axis-aligned, diag(spacing).
  std::array<double, 9> axes{};
  double time_step = 0;               // seconds between time steps, 0 if unknown
  std::string units = "";             // spatial units ("mm", "um"), empty if unknown
  std::string geometry_from;          // where spacing/origin came from, e.g. "TIFF XResolution"
  std::vector<std::string> warnings;  // metadata the reader could not use, one line each
  // physical value = file value * value_scale + value_offset (NIfTI scl_slope/scl_inter).
  double value_scale = 1.0;
  double value_offset = 0.0;
  // A value the format itself declares as background (OpenVDB's background): voxels equal to it
  // are empty unless the user chose another rule.
  std::optional<double> background;
  std::string description;  // one line for the summary, e.g. "HDF5 /exchange/data, chunks 64x64x64, gzip"
};

struct ReaderOptions {
  // raw
  std::optional<std::array<uint64_t, 4>> raw_dims;  // x, y, z, t (t = 1 when not given)
  std::optional<DType> raw_dtype;
  bool raw_big_endian = false;
  uint64_t raw_offset = 0;
  // HDF5
  std::string dataset;  // empty: /exchange/data if present, else the only 3D/4D dataset
  // OpenVDB
  std::string grid;  // empty: the only float grid, else the first
  // OME-Zarr: the multiscales dataset (level) to read, 0 = full size
  uint32_t zarr_level = 0;
  // Every format: --spacing / --origin / --units, which win over the file's own geometry.
  GeometryOverride geometry;
  // Name of the reader to force instead of probing ("raw", "hdf5", "nifti", "tiff", "vdb", "zarr").
  std::string format;
};

class VolumeReader {
 public:
  virtual ~VolumeReader() = default;
  virtual const VolumeInfo& info() const = 0;
  // Short format name, e.g. "hdf5".
  virtual const char* format_name() const = 0;
  // Slab depth (z-slices) that reads most efficiently, e.g. the HDF5 chunk depth. The caller
  // rounds it to a multiple of the brick depth.
  virtual uint64_t preferred_slab_depth() const { return 1; }
  // Tells the reader the slab depth the caller will use, so it can size caches (HDF5 chunk cache).
  virtual void set_slab_depth(uint64_t /*depth*/) {}
  // Reads z-slices [z0, z0 + nz) of time step t into dst, laid out x fastest, then y, then z, in
  // info().dtype and host byte order. dst holds dims[0] * dims[1] * nz elements.
  virtual Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) = 0;
  // Slices [z0, z0 + nz) of time step t where they already lie in memory laid out as read_slab
  // delivers them (a mapped file in host byte order), or null: then read_slab. The caller releases
  // a range it no longer needs with release_mapped (it leaves the process's resident set).
  virtual const void* mapped_slab(uint32_t /*t*/, uint64_t /*z0*/, uint64_t /*nz*/) { return nullptr; }
  virtual void release_mapped(const void* /*data*/, uint64_t /*nz*/) {}
  // Band reads, for slices too large to hold whole (tools/volume_tiles.cpp): true when read_band
  // works. read_band reads rows [y0, y0 + ny) of z-slices [z0, z0 + nz) of time step t into dst,
  // laid out like read_slab's output for a volume ny rows high (dims[0] * ny * nz elements).
  virtual bool reads_bands() const { return false; }
  // Tells the reader the band height (rows) the caller will read in, after set_slab_depth.
  virtual void set_band_rows(uint64_t /*rows*/) {}
  virtual Status read_band(uint32_t /*t*/, uint64_t /*z0*/, uint64_t /*nz*/, uint64_t /*y0*/, uint64_t /*ny*/,
                           void* /*dst*/) {
    return error(ErrorCode::kUnsupported, std::string(format_name()) + " input cannot be read in bands of rows");
  }
  // Box reads, for rows too long to hold a band of (tools/volume_tiles.cpp): true when read_box
  // works for any column range. read_box reads columns [x0, x0 + nx) of a band into dst (nx * ny
  // * nz elements, x fastest); the default serves the full width only, through read_band.
  virtual bool reads_boxes() const { return false; }
  virtual Status read_box(uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0, uint64_t nx,
                          void* dst) {
    if (x0 == 0 && nx == info().dims[0]) return read_band(t, z0, nz, y0, ny, dst);
    return error(ErrorCode::kUnsupported, std::string(format_name()) + " input cannot be read in columns");
  }
  // True when the input is known to hold large regions of zeros that box_is_zero can name (a
  // sparse file's holes, chunks never written): the converter then reads bands, skipping them.
  virtual bool sparse_input() { return false; }
  // True when every voxel of that box (as read_box) is known, without reading it, to be zero
  // bytes: a hole of a sparse file, chunks never written. False says nothing (read it).
  virtual bool box_is_zero(uint32_t /*t*/, uint64_t /*z0*/, uint64_t /*nz*/, uint64_t /*y0*/, uint64_t /*ny*/,
                           uint64_t /*x0*/, uint64_t /*nx*/) {
    return false;
  }
  // Input bytes read so far (for throughput figures and read-once checks).
  virtual uint64_t bytes_read() const { return 0; }
};

using VolumeReaderFactory = std::function<Result<std::unique_ptr<VolumeReader>>(const std::vector<std::string>& paths,
                                                                                const ReaderOptions& options)>;

struct VolumeReaderEntry {
  const char* name;                     // "hdf5"
  std::vector<std::string> extensions;  // lower case, with dot: ".h5", ".nii.gz"
  // True when the first bytes of the file identify this format (may be null: extension only).
  bool (*probe)(const unsigned char* head, size_t n);
  VolumeReaderFactory open;
};

// All built-in readers, in probe order.
const std::vector<VolumeReaderEntry>& volume_readers();

// Opens one volume from one or more paths (several paths: a TIFF stack in the given order; a
// directory or glob expands to its TIFF files sorted by name). Picks the reader by
// options.format, then magic bytes, then extension; raw needs options.raw_dims and raw_dtype.
// The file's geometry is checked (keep_valid_geometry) and options.geometry applied.
Result<std::unique_ptr<VolumeReader>> open_volume(const std::vector<std::string>& paths, const ReaderOptions& options);

// Element count helper with overflow check: dims[0]*dims[1]*nz*elem, or an error naming `what`.
Result<uint64_t> checked_volume_bytes(const std::array<uint64_t, 3>& dims, uint64_t nz, size_t elem_size,
                                      const std::string& what);

}  // namespace sokudo
