// NIfTI-1 and NIfTI-2 volumes (.nii, .nii.gz, .hdr/.img pairs), 3D and 4D, read out of core.
//
// Sources: the NIfTI-1 header definition (nifti1.h, NIfTI DFWG 2004) and the NIfTI-2 one
// (nifti2.h, 2011), both shipped with Debian's libnifti2-dev.
//
// The header is checked twice: first by our own parse of its raw bytes, which names the field
// and value a hostile or truncated file gets wrong (the library only says "bad header"), then
// by Debian's nifti2 library (nifti_image_read(.., 0): header only), which supplies the
// orientation matrices, units and scaling. Voxels are never loaded whole: read_slab() reads
// its z-slices with znzlib (plain or gzip) from the open image file, seeking forward only in
// the converter's increasing (t, z) order, and swaps bytes when the file's order is not ours.
//
// VolumeInfo mapping:
//   dims, timesteps  dim[1..3], dim[4] (dim[5..7] must be 1; dims beyond dim[0] count as 1)
//   dtype            the on-disk datatype (u8..u64, i8..i64, f32, f64; others are rejected)
//   spacing          |pixdim[1..3]| (1 where missing or zero)
//   time_step        pixdim[4] in seconds (xyzt_units ms/us converted; unknown taken as s)
//   value_scale/offset  scl_slope/scl_inter when scl_slope is finite and non-zero
//   origin           world position of voxel (0,0,0)'s corner, i.e. the sform (else qform)
//                    affine applied to index (-0.5, -0.5, -0.5); NIfTI's own translation is
//                    the position of that voxel's centre. Rotations are not kept.
#include <nifti2_io.h>
#include <sys/stat.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>

#include "formats/io/volume_readers_builtin.h"

namespace sokudo {

namespace {

// The nifti library prints diagnostics to stderr unless told otherwise.
void quiet_nifti_library() {
  static std::once_flag once;
  std::call_once(once, [] { nifti_set_debug_level(0); });
}

std::optional<DType> dtype_from_nifti(int code) {
  switch (code) {
    case DT_UINT8:
      return DType::kU8;
    case DT_INT8:
      return DType::kI8;
    case DT_UINT16:
      return DType::kU16;
    case DT_INT16:
      return DType::kI16;
    case DT_UINT32:
      return DType::kU32;
    case DT_INT32:
      return DType::kI32;
    case DT_UINT64:
      return DType::kU64;
    case DT_INT64:
      return DType::kI64;
    case DT_FLOAT32:
      return DType::kF32;
    case DT_FLOAT64:
      return DType::kF64;
    default:
      return std::nullopt;
  }
}

std::string nifti_type_name(int code) {
  switch (code) {
    case DT_BINARY:
      return "binary (1 bit)";
    case DT_COMPLEX64:
      return "complex64";
    case DT_COMPLEX128:
      return "complex128";
    case DT_COMPLEX256:
      return "complex256";
    case DT_RGB24:
      return "RGB24";
    case DT_RGBA32:
      return "RGBA32";
    case DT_FLOAT128:
      return "float128";
    default:
      return "code " + std::to_string(code);
  }
}

template <typename T>
T load(const unsigned char* p, bool swap) {
  T v;
  std::memcpy(&v, p, sizeof v);
  if (swap) byteswap_inplace(&v, 1, sizeof v);
  return v;
}

// What our own parse of the raw header bytes finds (before the library sees them).
struct RawHeader {
  int version = 0;  // 1 or 2
  bool swapped = false;
  bool single_file = true;  // "n+1"/"n+2" (else "ni1"/"ni2": .hdr + .img)
  int64_t dim[8] = {};
  int datatype = 0;
  int64_t vox_offset = 0;
  size_t header_size = 0;
};

Result<RawHeader> parse_raw_header(const std::string& path, const unsigned char* h, size_t n) {
  if (n < 4)
    return error(ErrorCode::kFormat, path + ": file has " + std::to_string(n) + " bytes, too short for a NIfTI header");
  RawHeader r;
  const int32_t size = load<int32_t>(h, false);
  const int32_t size_swapped = load<int32_t>(h, true);
  if (size == 348 || size == 540) {
    r.version = size == 348 ? 1 : 2;
  } else if (size_swapped == 348 || size_swapped == 540) {
    r.version = size_swapped == 348 ? 1 : 2;
    r.swapped = true;
  } else {
    return error(ErrorCode::kFormat, path + ": offset 0: sizeof_hdr is " + std::to_string(size) +
                                         ", neither 348 (NIfTI-1) nor 540 (NIfTI-2) in either byte order");
  }
  r.header_size = r.version == 1 ? 348 : 540;
  if (n < r.header_size) {
    return error(ErrorCode::kFormat, path + ": file ends at offset " + std::to_string(n) + ", inside the " +
                                         std::to_string(r.header_size) + "-byte NIfTI-" + std::to_string(r.version) +
                                         " header");
  }
  const unsigned char* magic = h + (r.version == 1 ? 344 : 4);
  if (std::memcmp(magic, r.version == 1 ? "n+1" : "n+2", 4) == 0) {
    r.single_file = true;
  } else if (std::memcmp(magic, r.version == 1 ? "ni1" : "ni2", 4) == 0) {
    r.single_file = false;
  } else {
    return error(ErrorCode::kUnsupported, path + ": no NIfTI magic at offset " + std::to_string(magic - h) +
                                              " (an ANALYZE 7.5 header?); only NIfTI-1 and NIfTI-2 are read");
  }
  if (r.version == 1) {
    for (int i = 0; i < 8; ++i) r.dim[i] = load<int16_t>(h + 40 + 2 * i, r.swapped);
    r.datatype = load<int16_t>(h + 70, r.swapped);
    const float vo = load<float>(h + 108, r.swapped);
    if (!std::isfinite(vo) || vo < 0 || vo > 9.0e15f) {
      return error(ErrorCode::kFormat,
                   path + ": offset 108: vox_offset " + std::to_string(vo) + " is not a valid file offset");
    }
    r.vox_offset = int64_t(vo);
  } else {
    r.datatype = load<int16_t>(h + 12, r.swapped);
    for (int i = 0; i < 8; ++i) r.dim[i] = load<int64_t>(h + 16 + 8 * i, r.swapped);
    r.vox_offset = load<int64_t>(h + 168, r.swapped);
    if (r.vox_offset < 0) {
      return error(ErrorCode::kFormat,
                   path + ": offset 168: vox_offset " + std::to_string(r.vox_offset) + " is negative");
    }
  }
  const size_t dim_at = r.version == 1 ? 40 : 16;
  if (r.dim[0] < 1 || r.dim[0] > 7) {
    return error(ErrorCode::kFormat, path + ": offset " + std::to_string(dim_at) + ": dim[0] = " +
                                         std::to_string(r.dim[0]) + " (the number of dimensions must be 1..7)");
  }
  for (int i = 1; i <= r.dim[0]; ++i) {
    if (r.dim[i] <= 0) {
      return error(ErrorCode::kFormat, path + ": dim[" + std::to_string(i) + "] = " + std::to_string(r.dim[i]) +
                                           " (every extent must be positive)");
    }
  }
  for (int i = 5; i <= r.dim[0]; ++i) {
    if (r.dim[i] != 1) {
      return error(ErrorCode::kUnsupported, path + ": dim[" + std::to_string(i) + "] = " + std::to_string(r.dim[i]) +
                                                ": only 3D volumes and 4D time series are read (dims 5-7 must be 1)");
    }
  }
  for (int i = int(r.dim[0]) + 1; i < 8; ++i) r.dim[i] = 1;
  if (r.single_file && r.vox_offset < int64_t(r.header_size)) {
    return error(ErrorCode::kFormat, path + ": vox_offset " + std::to_string(r.vox_offset) + " lies inside the " +
                                         std::to_string(r.header_size) + "-byte header");
  }
  return r;
}

uint64_t file_size_or_zero(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0 ? uint64_t(st.st_size) : 0;
}

class NiftiReader final : public VolumeReader {
 public:
  ~NiftiReader() override {
    if (!znz_isnull(fp_)) znzclose(fp_);
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "nifti"; }
  uint64_t preferred_slab_depth() const override { return 32; }
  uint64_t bytes_read() const override { return bytes_read_; }

  Status read_slab(uint32_t t, uint64_t z0, uint64_t nz, void* dst) override {
    assert(t < info_.timesteps && z0 + nz <= info_.dims[2]);
    const uint64_t slice = info_.dims[0] * info_.dims[1] * elem_;
    const uint64_t target = data_offset_ + (uint64_t(t) * info_.dims[2] + z0) * slice;
    if (target != pos_) {
      // gzip seeks forward by decompressing; backwards restarts the stream (correct, slower).
      if (znzseek(fp_, znz_off_t(target), SEEK_SET) < 0) {
        return error(ErrorCode::kFormat, image_path_ + ": cannot seek to offset " + std::to_string(target) +
                                             " (file shorter than its header says?)");
      }
      pos_ = target;
    }
    uint64_t left = nz * slice;
    auto* p = static_cast<unsigned char*>(dst);
    while (left > 0) {
      const size_t want = size_t(std::min<uint64_t>(left, uint64_t(1) << 28));
      const size_t got = znzread(p, 1, want, fp_);
      pos_ += got;
      bytes_read_ += got;
      if (got != want) {
        const uint64_t expected_end = data_offset_ + slice * info_.dims[2] * info_.timesteps;
        return error(ErrorCode::kFormat, image_path_ + ": data ends at offset " + std::to_string(pos_) +
                                             " but the header needs " + std::to_string(expected_end) +
                                             " bytes (truncated file)");
      }
      p += got;
      left -= got;
    }
    if (swap_ && elem_ > 1) byteswap_inplace(dst, size_t(nz * info_.dims[0] * info_.dims[1]), elem_);
    return Status::ok();
  }

  std::string image_path_;
  znzFile fp_ = nullptr;
  VolumeInfo info_;
  uint64_t data_offset_ = 0, pos_ = 0;
  size_t elem_ = 1;
  bool swap_ = false;
  uint64_t bytes_read_ = 0;
};

struct NiftiImageDeleter {
  void operator()(nifti_image* p) const { nifti_image_free(p); }
};

// The voxel-to-world map of the sform or qform `m` (voxel centres at integer indices): the corner
// of voxel 0 is the translation less half a voxel along every column; a map that is not a positive
// diagonal (rotation, flips, shear) is kept whole as VolumeInfo::axes with the spacing its column
// lengths. No map: voxel 0's centre at the origin. A singular or non-finite map is not used.
void set_world_map(const nifti_dmat44* m, const char* which, const std::string& file, VolumeInfo& info) {
  if (!m) {
    for (int a = 0; a < 3; ++a) info.origin[a] = -0.5 * info.spacing[a];
    return;
  }
  for (int r = 0; r < 3; ++r) {
    const double v = m->m[r][3] - 0.5 * (m->m[r][0] + m->m[r][1] + m->m[r][2]);
    info.origin[r] = std::isfinite(v) ? v : 0.0;
  }
  std::array<double, 9> a{};
  bool diagonal = true, finite = true;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      a[c * 3 + r] = m->m[r][c];
      finite = finite && std::isfinite(m->m[r][c]);
      diagonal = diagonal && (r == c ? m->m[r][c] > 0 : m->m[r][c] == 0);
    }
  if (diagonal) return;
  double len[3];
  for (int c = 0; c < 3; ++c) len[c] = std::hypot(a[c * 3], a[c * 3 + 1], a[c * 3 + 2]);
  const double det =
      a[0] * (a[4] * a[8] - a[7] * a[5]) - a[3] * (a[1] * a[8] - a[7] * a[2]) + a[6] * (a[1] * a[5] - a[4] * a[2]);
  // float32 rows: a singular map keeps a determinant of a few float epsilons.
  if (!finite || !(std::abs(det) > 1e-5 * len[0] * len[1] * len[2])) {
    info.warnings.push_back(file + ": the " + which +
                            " is singular or not finite; the volume is stored axis-aligned with pixdim");
    return;
  }
  info.axes = a;
  for (int c = 0; c < 3; ++c) info.spacing[c] = len[c];
}

double time_unit_seconds(int units) {
  switch (units) {
    case NIFTI_UNITS_UNKNOWN:
    case NIFTI_UNITS_SEC:
      return 1.0;
    case NIFTI_UNITS_MSEC:
      return 1e-3;
    case NIFTI_UNITS_USEC:
      return 1e-6;
    default:
      return 0.0;  // Hz, ppm, rad/s: the 4th axis is not time
  }
}

}  // namespace

bool probe_nifti(const unsigned char* head, size_t n) {
  // NIfTI-1 single file "n+1\0" at 344 (or a .hdr's "ni1\0"); NIfTI-2 "n+2\0"/"ni2\0" at 4.
  // A .nii.gz is compressed: the registry finds it by its extension.
  if (n >= 348 && (std::memcmp(head + 344, "n+1", 4) == 0 || std::memcmp(head + 344, "ni1", 4) == 0)) return true;
  if (n >= 8 && (std::memcmp(head + 4, "n+2", 4) == 0 || std::memcmp(head + 4, "ni2", 4) == 0)) return true;
  return false;
}

Result<std::unique_ptr<VolumeReader>> open_nifti_volume(const PathList& paths, const ReaderOptions&) {
  if (paths.size() != 1) return error(ErrorCode::kInvalidArgument, "NIfTI input takes exactly one file");
  quiet_nifti_library();
  const std::string& path = paths[0];

  // 1. Our own check of the raw header bytes (through znzlib, so .nii.gz works too).
  RawHeader raw;
  {
    znzFile f = znzopen(path.c_str(), "rb", nifti_is_gzfile(path.c_str()));
    if (znz_isnull(f)) {
      return error(errno == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                   path + ": cannot open: " + std::strerror(errno));
    }
    unsigned char h[540] = {};
    const size_t n = znzread(h, 1, sizeof h, f);
    znzclose(f);
    auto r = parse_raw_header(path, h, n);
    if (!r) return r.status();
    raw = *r;
  }
  const std::optional<DType> dtype = dtype_from_nifti(raw.datatype);
  if (!dtype) {
    return error(ErrorCode::kUnsupported, path + ": NIfTI datatype " + nifti_type_name(raw.datatype) +
                                              " is not supported (u8, i8, u16, i16, u32, i32, u64, i64, f32, f64 are)");
  }
  const std::array<uint64_t, 3> dims{uint64_t(raw.dim[1]), uint64_t(raw.dim[2]), uint64_t(raw.dim[3])};
  const uint64_t timesteps = uint64_t(raw.dim[4]);
  auto volume_bytes = checked_volume_bytes(dims, dims[2], dtype_size(*dtype), path);
  if (!volume_bytes) return volume_bytes.status();
  if (timesteps > UINT32_MAX || *volume_bytes > (uint64_t(INT64_MAX) - uint64_t(raw.vox_offset)) / timesteps) {
    return error(ErrorCode::kOutOfRange, path + ": dims " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) +
                                             "x" + std::to_string(dims[2]) + "x" + std::to_string(timesteps) + " of " +
                                             dtype_name(*dtype) + " overflow 64-bit file offsets");
  }
  const uint64_t data_bytes = *volume_bytes * timesteps;

  // 2. The library's reading of the header (no data).
  std::unique_ptr<nifti_image, NiftiImageDeleter> nim(nifti_image_read(path.c_str(), 0));
  if (!nim) return error(ErrorCode::kFormat, path + ": the NIfTI library rejects the header");
  auto reader = std::make_unique<NiftiReader>();
  reader->image_path_ = nim->iname ? nim->iname : path;
  reader->data_offset_ = uint64_t(nim->iname_offset);
  reader->elem_ = dtype_size(*dtype);
  reader->swap_ = nim->byteorder != nifti_short_order();

  // 3. The data must lie inside the image file. A gzip file's length is known only by reading
  // it, so there the check happens as slabs are read.
  const bool gz = nifti_is_gzfile(reader->image_path_.c_str()) != 0;
  if (!gz) {
    const uint64_t size = file_size_or_zero(reader->image_path_);
    if (reader->data_offset_ > size) {
      return error(ErrorCode::kFormat, reader->image_path_ + ": vox_offset " + std::to_string(reader->data_offset_) +
                                           " lies beyond the end of the file (" + std::to_string(size) + " bytes)");
    }
    if (size - reader->data_offset_ < data_bytes) {
      return error(ErrorCode::kFormat,
                   reader->image_path_ + ": file has " + std::to_string(size) + " bytes but the header needs " +
                       std::to_string(reader->data_offset_ + data_bytes) + " (" + std::to_string(dims[0]) + "x" +
                       std::to_string(dims[1]) + "x" + std::to_string(dims[2]) + "x" + std::to_string(timesteps) + " " +
                       dtype_name(*dtype) + " from offset " + std::to_string(reader->data_offset_) +
                       "): truncated file");
    }
  }
  reader->fp_ = znzopen(reader->image_path_.c_str(), "rb", gz);
  if (znz_isnull(reader->fp_))
    return error(ErrorCode::kIo, reader->image_path_ + ": cannot open: " + std::strerror(errno));

  VolumeInfo& info = reader->info_;
  info.dims = dims;
  info.timesteps = uint32_t(timesteps);
  info.dtype = *dtype;
  for (int a = 0; a < 3; ++a) {
    const double d = std::fabs(nim->pixdim[a + 1]);
    info.spacing[a] = std::isfinite(d) && d > 0 && a < raw.dim[0] ? d : 1.0;
  }
  if (timesteps > 1 && std::isfinite(nim->pixdim[4]) && nim->pixdim[4] > 0) {
    info.time_step = nim->pixdim[4] * time_unit_seconds(nim->time_units);
  }
  switch (nim->xyz_units) {
    case NIFTI_UNITS_METER:
      info.units = "m";
      break;
    case NIFTI_UNITS_MM:
      info.units = "mm";
      break;
    case NIFTI_UNITS_MICRON:
      info.units = "um";
      break;
    default:
      break;
  }
  if (std::isfinite(nim->scl_slope) && nim->scl_slope != 0.0) {
    info.value_scale = nim->scl_slope;
    info.value_offset = std::isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
  }
  const nifti_dmat44* m = nim->sform_code > 0 ? &nim->sto_xyz : nim->qform_code > 0 ? &nim->qto_xyz : nullptr;
  info.geometry_from = std::string("NIfTI pixdim") + (nim->sform_code > 0   ? ", sform"
                                                      : nim->qform_code > 0 ? ", qform"
                                                                            : "");
  set_world_map(m, nim->sform_code > 0 ? "sform" : "qform", reader->image_path_, info);
  info.description =
      std::string("NIfTI-") + std::to_string(raw.version) + (raw.single_file ? "" : " (.hdr/.img)") + " " +
      dtype_name(*dtype) + (reader->swap_ ? " big-endian" : "") + (gz ? ", gzip" : "") +
      (info.value_scale != 1.0 || info.value_offset != 0.0
           ? ", scl_slope " + std::to_string(info.value_scale) + " scl_inter " + std::to_string(info.value_offset)
           : "");
  return std::unique_ptr<VolumeReader>(std::move(reader));
}

}  // namespace sokudo
