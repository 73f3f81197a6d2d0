#include "tools/value_table.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "formats/archive/target_clones.h"

namespace sokudo {

namespace {

bool small_integer(DType t) { return t == DType::kU8 || t == DType::kI8 || t == DType::kU16 || t == DType::kI16; }

// The source value of bit pattern p (8 or 16 bits wide).
int32_t value_of_pattern(DType t, uint32_t p) {
  switch (t) {
    case DType::kI8:
      return int8_t(uint8_t(p));
    case DType::kI16:
      return int16_t(uint16_t(p));
    default:
      return int32_t(p);
  }
}

// The hot loop: the stored value and the error's rank per voxel. S is the unsigned type of the
// source's width (patterns), D the stored element (by width: the table holds its bytes).
// Four running maxima: one would chain every voxel's compare on the previous one.
template <typename S, typename D>
uint16_t lookup(const S* src, D* dst, size_t n, const D* table, const uint16_t* rank, uint16_t max_rank) {
  uint16_t r[4] = {max_rank, max_rank, max_rank, max_rank};
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (size_t k = 0; k < 4; ++k) {
      const S p = src[i + k];
      dst[i + k] = table[p];
      r[k] = std::max(r[k], rank[p]);
    }
  }
  for (; i < n; ++i) {
    dst[i] = table[src[i]];
    r[0] = std::max(r[0], rank[src[i]]);
  }
  return std::max(std::max(r[0], r[1]), std::max(r[2], r[3]));
}

template <typename S>
uint16_t lookup_to(const S* src, void* dst, size_t n, const unsigned char* table, size_t es, const uint16_t* rank,
                   uint16_t r) {
  switch (es) {
    case 1:
      return lookup(src, static_cast<uint8_t*>(dst), n, reinterpret_cast<const uint8_t*>(table), rank, r);
    case 2:
      return lookup(src, static_cast<uint16_t*>(dst), n, reinterpret_cast<const uint16_t*>(table), rank, r);
    case 4:
      return lookup(src, static_cast<uint32_t*>(dst), n, reinterpret_cast<const uint32_t*>(table), rank, r);
    default:
      return lookup(src, static_cast<uint64_t*>(dst), n, reinterpret_cast<const uint64_t*>(table), rank, r);
  }
}

// Min and max of the source values: a loop the compiler vectorises.
template <typename T>
SOKUDO_TARGET_CLONES void min_max(const T* v, size_t n, int32_t& lo, int32_t& hi) {
  T a = v[0], b = v[0];
  for (size_t i = 1; i < n; ++i) {
    a = std::min(a, v[i]);
    b = std::max(b, v[i]);
  }
  lo = a;
  hi = b;
}

void min_max(DType t, const void* src, size_t n, int32_t& lo, int32_t& hi) {
  switch (t) {
    case DType::kU8:
      return min_max(static_cast<const uint8_t*>(src), n, lo, hi);
    case DType::kI8:
      return min_max(static_cast<const int8_t*>(src), n, lo, hi);
    case DType::kU16:
      return min_max(static_cast<const uint16_t*>(src), n, lo, hi);
    default:
      return min_max(static_cast<const int16_t*>(src), n, lo, hi);
  }
}

// Voxels whose value lies outside [lo, hi]: a compare-and-count loop the compiler vectorises.
template <typename T>
SOKUDO_TARGET_CLONES uint64_t count_outside(const T* v, size_t n, T lo, T hi) {
  uint64_t c = 0;
  for (size_t i = 0; i < n; ++i) c += uint64_t((v[i] < lo) | (v[i] > hi));
  return c;
}

uint64_t count_outside(DType t, const void* src, size_t n, int32_t lo, int32_t hi) {
  switch (t) {
    case DType::kU8:
      return count_outside(static_cast<const uint8_t*>(src), n, uint8_t(lo), uint8_t(hi));
    case DType::kI8:
      return count_outside(static_cast<const int8_t*>(src), n, int8_t(lo), int8_t(hi));
    case DType::kU16:
      return count_outside(static_cast<const uint16_t*>(src), n, uint16_t(lo), uint16_t(hi));
    default:
      return count_outside(static_cast<const int16_t*>(src), n, int16_t(lo), int16_t(hi));
  }
}

}  // namespace

void ValueTable::Occurrence::merge(const Occurrence& o) {
  if (!o.any) return;
  min = any ? std::min(min, o.min) : o.min;
  max = any ? std::max(max, o.max) : o.max;
  max_rank = any ? std::max(max_rank, o.max_rank) : o.max_rank;
  any = true;
  clamped += o.clamped;
}

std::unique_ptr<ValueTable> ValueTable::build(const ValueMapping& m) {
  if (!small_integer(m.file_dtype)) return nullptr;
  std::unique_ptr<ValueTable> t(new ValueTable());
  t->file_dtype_ = m.file_dtype;
  t->stored_dtype_ = m.stored_dtype;
  t->patterns_ = 1u << (8 * dtype_size(m.file_dtype));
  const size_t es = dtype_size(m.stored_dtype), fs = dtype_size(m.file_dtype);
  t->stored_.resize(size_t(t->patterns_) * es);
  t->physical_.resize(t->patterns_);
  std::vector<double> error(t->patterns_);
  std::vector<uint8_t> clamped(t->patterns_);
  // Each pattern through the general path on its own, so every entry is what that path gives.
  int32_t lo = INT32_MAX, hi = INT32_MIN;  // range of values that are not clamped
  for (uint32_t p = 0; p < t->patterns_; ++p) {
    unsigned char in[2];
    std::memcpy(in, &p, fs);  // little-endian host: the low bytes are the pattern
    MappingStats st;
    map_values(m, in, t->stored_.data() + size_t(p) * es, 1, st);
    if (st.nonfinite || !st.any_finite) return nullptr;
    t->physical_[p] = st.value_min;
    error[p] = st.max_error;
    clamped[p] = st.clamped != 0;
    if (!st.clamped) {
      lo = std::min(lo, value_of_pattern(m.file_dtype, p));
      hi = std::max(hi, value_of_pattern(m.file_dtype, p));
    }
  }
  // The clamped values must be exactly those outside [lo, hi] (monotonic mappings clamp at the
  // ends), so that counting by range equals counting by table.
  for (uint32_t p = 0; p < t->patterns_; ++p) {
    const int32_t v = value_of_pattern(m.file_dtype, p);
    if (bool(clamped[p]) != (v < lo || v > hi)) return nullptr;
    t->any_clamped_ |= bool(clamped[p]);
  }
  // Physical values must grow or shrink with the source value, so that the range is the range
  // of the two extreme values (true of v * scale + offset, checked rather than assumed).
  const auto by_value = [&](int32_t v) { return t->physical_[uint32_t(v) & (t->patterns_ - 1)]; };
  const int32_t vlo = dtype_is_signed(m.file_dtype) ? -int32_t(t->patterns_ / 2) : 0;
  const int32_t vhi = vlo + int32_t(t->patterns_) - 1;
  bool up = true, down = true;
  for (int32_t v = vlo; v < vhi; ++v) {
    up &= by_value(v) <= by_value(v + 1);
    down &= by_value(v) >= by_value(v + 1);
  }
  if (!up && !down) return nullptr;
  t->errors_ = error;
  std::sort(t->errors_.begin(), t->errors_.end());
  t->errors_.erase(std::unique(t->errors_.begin(), t->errors_.end()), t->errors_.end());
  if (t->errors_.size() > 65536) return nullptr;
  t->rank_.resize(t->patterns_);
  for (uint32_t p = 0; p < t->patterns_; ++p) {
    t->rank_[p] = uint16_t(std::lower_bound(t->errors_.begin(), t->errors_.end(), error[p]) - t->errors_.begin());
  }
  t->keep_lo_ = lo;  // lo > hi (INT32_MAX, INT32_MIN) when every value clamps: map() counts them all
  t->keep_hi_ = hi;
  return t;
}

void ValueTable::map(const void* src, void* dst, size_t n, Occurrence& occ) const {
  if (n == 0) return;
  const size_t es = dtype_size(stored_dtype_);
  const uint16_t r = occ.any ? occ.max_rank : 0;
  occ.max_rank = patterns_ == 256
                     ? lookup_to(static_cast<const uint8_t*>(src), dst, n, stored_.data(), es, rank_.data(), r)
                     : lookup_to(static_cast<const uint16_t*>(src), dst, n, stored_.data(), es, rank_.data(), r);
  int32_t lo = 0, hi = 0;
  min_max(file_dtype_, src, n, lo, hi);
  occ.min = occ.any ? std::min(occ.min, lo) : lo;
  occ.max = occ.any ? std::max(occ.max, hi) : hi;
  occ.any = true;
  if (!any_clamped_) return;
  if (keep_lo_ > keep_hi_)
    occ.clamped += n;
  else
    occ.clamped += count_outside(file_dtype_, src, n, keep_lo_, keep_hi_);
}

MappingStats ValueTable::stats(const Occurrence& occ) const {
  MappingStats st;
  if (!occ.any) return st;
  const double a = physical_[uint32_t(occ.min) & (patterns_ - 1)], b = physical_[uint32_t(occ.max) & (patterns_ - 1)];
  st.value_min = std::min(a, b);
  st.value_max = std::max(a, b);
  st.any_finite = true;
  st.max_error = errors_[occ.max_rank];
  st.clamped = occ.clamped;
  return st;
}

}  // namespace sokudo
