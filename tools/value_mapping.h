// ValueMapping: source values -> stored values -> physical values, and the error it costs.
//
//   physical = file value * file_scale + file_offset        (the reader's own scaling, e.g. NIfTI)
//   stored   = native: the file value itself (lossless); u8/u16: round((physical - lo) / step)
//              clamped to the type; f16/f32: physical rounded to the type
//   physical' = stored * scale + offset                       (recorded in the archive)
//   extracted = physical' converted to the source dtype (round half to even, saturate)
//
// Non-finite physical values (float sources): native, f16 and f32 stores keep them (NaN stays
// NaN, +-Inf stays +-Inf); u8/u16 stores map NaN to stored 0 and +-Inf to the window ends; all
// are counted and excluded from statistics and from the error bound. Finite values beyond the
// f16/f32 range saturate to the largest finite value and are counted as clamped.
#pragma once

#include <cstddef>
#include <cstdint>

#include "formats/archive/dtype.h"

namespace sokudo {

enum class StoreMode { kNative, kU8, kU16, kF16, kF32 };

struct ValueMapping {
  DType file_dtype = DType::kU8;  // what the reader delivers
  double file_scale = 1, file_offset = 0;
  DType source_dtype = DType::kU8;  // dtype of physical source values (file dtype, or scaled_source_dtype)
  DType stored_dtype = DType::kU8;
  StoreMode mode = StoreMode::kNative;
  double window_lo = 0, window_hi = 1;  // quantized modes
  double scale = 1, offset = 0;         // stored -> physical

  static ValueMapping make(DType file_dtype, double file_scale, double file_offset, StoreMode mode, double window_lo,
                           double window_hi);
  bool file_is_scaled() const { return file_scale != 1.0 || file_offset != 0.0; }
  double physical_from_file(double v) const { return v * file_scale + file_offset; }
  double physical_from_stored(double s) const { return s * scale + offset; }
  // The value extract writes for a stored value, as double (already rounded to source_dtype).
  double extracted_from_stored(double s) const;
};

// The dtype of the physical values of a scaled input (physical = file * scale + offset): f64 for
// f64 files, f32 for other float files; for integer files f32 unless the scaled full range of
// the file type overflows f32, |scale| is below f32's normal range, or f32's step at the largest
// magnitude exceeds |scale| (neighbouring integers would merge), and f64 then.
DType scaled_source_dtype(DType file_dtype, double scale, double offset);

struct MappingStats {
  double value_min = 0, value_max = 0;  // physical, finite values only
  bool any_finite = false;
  double max_error = 0;  // max |extracted - source physical|
  uint64_t nonfinite = 0;
  uint64_t clamped = 0;  // outside the quantization window
  void merge(const MappingStats& o);
};

// Converts n file values (file_dtype) at src into stored values at dst, accumulating stats.
void map_values(const ValueMapping& m, const void* src, void* dst, size_t n, MappingStats& stats);

}  // namespace sokudo
