// NIfTI single-file writer for `sokudo extract`: .nii, or .nii.gz (gzip through znzlib).
//
// NIfTI-1, or NIfTI-2 when an extent exceeds NIfTI-1's 16-bit dim fields or a value the header
// carries (scl_slope / scl_inter, spacing, origin, time step) is not exactly a float, since
// NIfTI-1 stores those as float32 and NIfTI-2 as double (a slope of 1e300 or 1e-7 written to
// NIfTI-1 would change every value). The header comes
// from Debian's nifti2 library (nifti_make_new_nim + nifti_convert_nim2n?hdr, so every field
// the standard defines has its library default); the voxels stream out one time step at a
// time after it, so memory stays at one time step. All time steps go into one 4D file.
//
// Geometry: pixdim[1..3] = spacing, pixdim[4] = time_step (seconds); qform and sform are both
// the axis-aligned affine (code 1, scanner) whose translation puts voxel (0,0,0)'s centre at
// origin + spacing / 2 (VolumeInfo's origin is the corner; see nifti_reader.cpp).
// Values: scl_slope/scl_inter from the request, so stored integers plus their scaling
// reproduce the input's raw values exactly.
#include <algorithm>
#include <nifti2_io.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>

#include "formats/archive/atomic_file.h"
#include "formats/io/volume_writer.h"

namespace sokudo {

namespace {

int nifti_datatype(DType t) {
  switch (t) {
    case DType::kU8:
      return DT_UINT8;
    case DType::kI8:
      return DT_INT8;
    case DType::kU16:
      return DT_UINT16;
    case DType::kI16:
      return DT_INT16;
    case DType::kU32:
      return DT_UINT32;
    case DType::kI32:
      return DT_INT32;
    case DType::kU64:
      return DT_UINT64;
    case DType::kI64:
      return DT_INT64;
    case DType::kF16:  // NIfTI has no half float: widened to f32
    case DType::kF32:
      return DT_FLOAT32;
    case DType::kF64:
      return DT_FLOAT64;
  }
  return DT_UNKNOWN;
}

int space_units(const std::string& u) {
  if (u == "mm") return NIFTI_UNITS_MM;
  if (u == "um") return NIFTI_UNITS_MICRON;
  if (u == "m") return NIFTI_UNITS_METER;
  return NIFTI_UNITS_UNKNOWN;
}

struct NiftiImageDeleter {
  void operator()(nifti_image* p) const { nifti_image_free(p); }
};

}  // namespace

// The voxel-centre map of the request (diag(spacing), or its axes) as the sform, and the nearest
// qform (rotation and flips; a shear is in the sform alone).
void set_world_map(nifti_image* nim, const VolumeWriteRequest& q) {
  const bool axes = std::any_of(q.axes.begin(), q.axes.end(), [](double a) { return a != 0; });
  std::memset(&nim->sto_xyz, 0, sizeof nim->sto_xyz);
  for (int r = 0; r < 3; ++r) {
    double centre = q.origin[r];
    for (int c = 0; c < 3; ++c) {
      nim->sto_xyz.m[r][c] = axes ? q.axes[c * 3 + r] : (r == c ? q.spacing[r] : 0.0);
      centre += 0.5 * nim->sto_xyz.m[r][c];
    }
    nim->sto_xyz.m[r][3] = centre;
  }
  nim->sto_xyz.m[3][3] = 1.0;
  nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  nim->sform_code = NIFTI_XFORM_SCANNER_ANAT;
  double dx, dy, dz;
  nifti_dmat44_to_quatern(nim->sto_xyz, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d, &nim->qoffset_x,
                          &nim->qoffset_y, &nim->qoffset_z, &dx, &dy, &dz, &nim->qfac);
  if (!axes) {  // exactly the identity rotation (the conversion's rounding aside)
    nim->quatern_b = nim->quatern_c = nim->quatern_d = 0.0;
    nim->qfac = 1.0;
  }
}

Status write_nifti_volume(const VolumeWriteRequest& q) {
  static std::once_flag quiet;
  std::call_once(quiet, [] { nifti_set_debug_level(0); });
  const bool gz = q.path.ends_with(".nii.gz");
  if (!gz && !q.path.ends_with(".nii")) {
    return error(ErrorCode::kInvalidArgument, q.path + ": a NIfTI output needs the extension .nii or .nii.gz");
  }
  for (int a = 0; a < 3; ++a) {
    if (q.dims[a] == 0 || q.dims[a] > uint64_t(INT32_MAX)) {
      return error(ErrorCode::kOutOfRange,
                   q.path + ": extent " + std::to_string(q.dims[a]) + " cannot be written to NIfTI");
    }
  }
  auto float_exact = [](double v) { return double(float(v)) == v; };
  bool floats_exact =
      float_exact(q.scl_slope) && float_exact(q.scl_inter) && float_exact(q.timesteps > 1 ? q.time_step : 0.0);
  for (int a = 0; a < 3; ++a)
    floats_exact = floats_exact && float_exact(q.spacing[a]) && float_exact(q.origin[a] + 0.5 * q.spacing[a]);
  for (int r = 0; r < 3; ++r) {  // a rotated map's translation: voxel 0's centre
    double centre = q.origin[r];
    for (int c = 0; c < 3; ++c)
      centre += 0.5 * q.axes[c * 3 + r], floats_exact = floats_exact && float_exact(q.axes[c * 3 + r]);
    floats_exact = floats_exact && float_exact(centre);
  }
  const bool nifti2 =
      q.dims[0] > 32767 || q.dims[1] > 32767 || q.dims[2] > 32767 || q.timesteps > 32767 || !floats_exact;
  const DType file_type = q.dtype == DType::kF16 ? DType::kF32 : q.dtype;

  int64_t dims[8] = {q.timesteps > 1 ? 4 : 3,
                     int64_t(q.dims[0]),
                     int64_t(q.dims[1]),
                     int64_t(q.dims[2]),
                     int64_t(q.timesteps),
                     1,
                     1,
                     1};
  std::unique_ptr<nifti_image, NiftiImageDeleter> nim(nifti_make_new_nim(dims, nifti_datatype(q.dtype), 0));
  if (!nim) return error(ErrorCode::kInternal, q.path + ": the NIfTI library could not make a header");
  double* d[4] = {&nim->dx, &nim->dy, &nim->dz, &nim->dt};
  for (int a = 0; a < 3; ++a) nim->pixdim[a + 1] = *d[a] = q.spacing[a];
  nim->pixdim[4] = nim->dt = q.timesteps > 1 ? q.time_step : 0.0;
  nim->xyz_units = space_units(q.units);
  nim->time_units = NIFTI_UNITS_SEC;
  nim->scl_slope = q.scl_slope;
  nim->scl_inter = q.scl_inter;
  set_world_map(nim.get(), q);
  std::snprintf(nim->descrip, sizeof nim->descrip, "sokudo extract");

  std::vector<unsigned char> header;
  if (nifti2) {
    nifti_2_header h{};
    if (nifti_convert_nim2n2hdr(nim.get(), &h) != 0)
      return error(ErrorCode::kInternal, q.path + ": NIfTI-2 header conversion failed");
    std::memcpy(h.magic, "n+2\0\r\n\032\n", 8);
    h.vox_offset = 544;
    header.resize(sizeof h);
    std::memcpy(header.data(), &h, sizeof h);
  } else {
    nifti_1_header h{};
    if (nifti_convert_nim2n1hdr(nim.get(), &h) != 0)
      return error(ErrorCode::kInternal, q.path + ": NIfTI-1 header conversion failed");
    std::memcpy(h.magic, "n+1", 4);
    h.vox_offset = 352;
    header.resize(sizeof h);
    std::memcpy(header.data(), &h, sizeof h);
  }
  header.resize(header.size() + 4, 0);  // the extension flag: no extensions

  TemporaryFile tmp(temporary_name_for(q.path, gz ? ".nii.gz" : ".nii"));
  znzFile f = znzopen(tmp.path().c_str(), "wb", gz ? 1 : 0);
  if (znz_isnull(f))
    return error(ErrorCode::kIo, q.path + ": cannot create " + tmp.path() + ": " + std::strerror(errno));
  auto fail = [&](const std::string& what) {
    const int err = errno;
    znzclose(f);
    return error(ErrorCode::kIo, q.path + ": " + what + (err ? std::string(": ") + std::strerror(err) : std::string()) +
                                     "; nothing published");
  };
  if (znzwrite(header.data(), 1, header.size(), f) != header.size()) return fail("write failed");
  const uint64_t n = q.dims[0] * q.dims[1] * q.dims[2];
  std::vector<unsigned char> buf(size_t(n * dtype_size(q.dtype)));
  std::vector<unsigned char> widened(file_type != q.dtype ? size_t(n * dtype_size(file_type)) : 0);
  for (uint32_t t = 0; t < q.timesteps; ++t) {
    Status s = q.fetch(t, buf.data());
    if (!s.is_ok()) {
      znzclose(f);
      return s;
    }
    const unsigned char* out = buf.data();
    size_t bytes = buf.size();
    if (!widened.empty()) {
      for (uint64_t i = 0; i < n; ++i)
        store_from_double(file_type, widened.data(), size_t(i), load_as_double(q.dtype, buf.data(), size_t(i)));
      out = widened.data();
      bytes = widened.size();
    }
    for (size_t done = 0; done < bytes;) {
      const size_t want = std::min<size_t>(bytes - done, size_t(1) << 28);
      if (znzwrite(out + done, 1, want, f) != want) return fail("write failed");
      done += want;
    }
  }
  errno = 0;
  if (znzclose(f) != 0)
    return error(ErrorCode::kIo, q.path + ": write failed on close: " + std::strerror(errno) + "; nothing published");
  return tmp.publish(q.path);
}

}  // namespace sokudo
