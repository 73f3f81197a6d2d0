#include "tools/value_mapping.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include "formats/archive/target_clones.h"

namespace sokudo {

DType scaled_source_dtype(DType file_dtype, double scale, double offset) {
  if (file_dtype == DType::kF64) return DType::kF64;
  if (dtype_is_float(file_dtype)) return DType::kF32;
  // Integers: f32 unless it would overflow, fall below its normal range, or merge neighbouring
  // integers (its step at the largest magnitude exceeds the scale).
  const double a = std::fabs(dtype_lowest(file_dtype) * scale + offset);
  const double b = std::fabs(dtype_highest(file_dtype) * scale + offset);
  const double largest = std::max(a, b);
  if (!(largest <= double(FLT_MAX)) || std::fabs(scale) < double(FLT_MIN)) return DType::kF64;
  int e = 0;
  std::frexp(largest, &e);  // largest in [2^(e-1), 2^e): the f32 step there is 2^(e-24)
  return std::ldexp(1.0, e - 24) > std::fabs(scale) ? DType::kF64 : DType::kF32;
}

ValueMapping ValueMapping::make(DType file_dtype, double file_scale, double file_offset, StoreMode mode,
                                double window_lo, double window_hi) {
  ValueMapping m;
  m.file_dtype = file_dtype;
  m.file_scale = file_scale;
  m.file_offset = file_offset;
  m.mode = mode;
  m.source_dtype = file_dtype;
  if (m.file_is_scaled()) m.source_dtype = scaled_source_dtype(file_dtype, file_scale, file_offset);
  switch (mode) {
    case StoreMode::kNative:
      m.stored_dtype = file_dtype;
      m.scale = file_scale;
      m.offset = file_offset;
      break;
    case StoreMode::kU8:
    case StoreMode::kU16: {
      m.stored_dtype = mode == StoreMode::kU8 ? DType::kU8 : DType::kU16;
      const double levels = mode == StoreMode::kU8 ? 255.0 : 65535.0;
      m.window_lo = window_lo;
      m.window_hi = window_hi > window_lo ? window_hi : window_lo + 1.0;
      m.scale = (m.window_hi - m.window_lo) / levels;
      m.offset = m.window_lo;
      break;
    }
    case StoreMode::kF16:
      m.stored_dtype = DType::kF16;
      break;
    case StoreMode::kF32:
      m.stored_dtype = DType::kF32;
      break;
  }
  return m;
}

double ValueMapping::extracted_from_stored(double s) const {
  unsigned char buf[8];
  store_from_double(source_dtype, buf, 0, physical_from_stored(s));
  return load_as_double(source_dtype, buf, 0);
}

void MappingStats::merge(const MappingStats& o) {
  if (o.any_finite) {
    value_min = any_finite ? std::min(value_min, o.value_min) : o.value_min;
    value_max = any_finite ? std::max(value_max, o.value_max) : o.value_max;
    any_finite = true;
  }
  max_error = std::max(max_error, o.max_error);
  nonfinite += o.nonfinite;
  clamped += o.clamped;
}

namespace {

// Min and max in the source's own type (integers: a loop the compiler vectorises; floats skip
// NaN and +-Inf, counted as non-finite), converted to double once.
template <typename F>
SOKUDO_TARGET_CLONES void range_stats(const F* v, size_t n, MappingStats& st) {
  if (n == 0) return;
  F lo = std::numeric_limits<F>::max(), hi = std::numeric_limits<F>::lowest();
  uint64_t nonfinite = 0;
  bool any = false;
  if constexpr (std::is_floating_point_v<F>) {
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(v[i])) {
        ++nonfinite;
        continue;
      }
      lo = std::min(lo, v[i]);
      hi = std::max(hi, v[i]);
      any = true;
    }
  } else {
    for (size_t i = 0; i < n; ++i) {
      lo = std::min(lo, v[i]);
      hi = std::max(hi, v[i]);
    }
    any = true;
  }
  st.nonfinite += nonfinite;
  if (!any) return;
  st.value_min = st.any_finite ? std::min(st.value_min, double(lo)) : double(lo);
  st.value_max = st.any_finite ? std::max(st.value_max, double(hi)) : double(hi);
  st.any_finite = true;
}

template <typename F>
void native_unscaled(const void* src, void* dst, size_t n, MappingStats& st) {
  std::memcpy(dst, src, n * sizeof(F));
  range_stats(static_cast<const F*>(src), n, st);
}

}  // namespace

void map_values(const ValueMapping& m, const void* src, void* dst, size_t n, MappingStats& st) {
  if (m.mode == StoreMode::kNative && !m.file_is_scaled()) {
    switch (m.file_dtype) {
      case DType::kU8:
        return native_unscaled<uint8_t>(src, dst, n, st);
      case DType::kI8:
        return native_unscaled<int8_t>(src, dst, n, st);
      case DType::kU16:
        return native_unscaled<uint16_t>(src, dst, n, st);
      case DType::kI16:
        return native_unscaled<int16_t>(src, dst, n, st);
      case DType::kU32:
        return native_unscaled<uint32_t>(src, dst, n, st);
      case DType::kI32:
        return native_unscaled<int32_t>(src, dst, n, st);
      case DType::kU64:
        return native_unscaled<uint64_t>(src, dst, n, st);
      case DType::kI64:
        return native_unscaled<int64_t>(src, dst, n, st);
      case DType::kF32:
        return native_unscaled<float>(src, dst, n, st);
      case DType::kF64:
        return native_unscaled<double>(src, dst, n, st);
      case DType::kF16:
        break;
    }
  }
  // General path, in double. Native with a file scaling: stored = file value (copied), the
  // physical value is what is measured.
  MappingStats local = st;
  double lo = local.any_finite ? local.value_min : INFINITY, hi = local.any_finite ? local.value_max : -INFINITY;
  const double inv_scale = (m.mode == StoreMode::kU8 || m.mode == StoreMode::kU16) ? 1.0 / m.scale : 0.0;
  const double qmax = m.mode == StoreMode::kU8 ? 255.0 : 65535.0;
  for (size_t i = 0; i < n; ++i) {
    const double fv = load_as_double(m.file_dtype, src, i);
    const double phys = m.physical_from_file(fv);
    const bool finite = std::isfinite(phys);
    double stored = 0;
    switch (m.mode) {
      case StoreMode::kNative:
        stored = fv;
        break;
      case StoreMode::kU8:
      case StoreMode::kU16:
        if (std::isnan(phys)) {
          stored = 0;
        } else {
          stored = std::nearbyint((phys - m.window_lo) * inv_scale);
          if (stored < 0 || stored > qmax) {
            ++local.clamped;
            stored = std::clamp(stored, 0.0, qmax);
          }
        }
        break;
      case StoreMode::kF16:
      case StoreMode::kF32: {
        // Finite values beyond the type's range saturate to its largest finite value (counted as
        // clamped) instead of becoming Inf.
        const double lim = dtype_highest(m.stored_dtype);
        stored = phys;
        if (finite && std::fabs(phys) > lim) {
          stored = std::copysign(lim, phys);
          ++local.clamped;
        }
        break;
      }
    }
    if (m.mode == StoreMode::kNative) {
      std::memcpy(static_cast<unsigned char*>(dst) + i * dtype_size(m.stored_dtype),
                  static_cast<const unsigned char*>(src) + i * dtype_size(m.file_dtype), dtype_size(m.stored_dtype));
    } else {
      store_from_double(m.stored_dtype, dst, i, stored);
    }
    if (!finite) {
      ++local.nonfinite;
      continue;
    }
    lo = std::min(lo, phys);
    hi = std::max(hi, phys);
    // The error is measured on exactly what extract will write.
    const double s = load_as_double(m.stored_dtype, dst, i);
    unsigned char sb[8];
    store_from_double(m.source_dtype, sb, 0, phys);
    const double source = load_as_double(m.source_dtype, sb, 0);
    const double err = std::fabs(m.extracted_from_stored(s) - source);
    if (err > local.max_error) local.max_error = err;
  }
  if (lo <= hi) {
    local.value_min = lo;
    local.value_max = hi;
    local.any_finite = true;
  }
  st = local;
}

}  // namespace sokudo
