#include "tools/brick_classifier.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include "formats/archive/target_clones.h"

namespace sokudo {

void cut_brick(const LayerView& L, uint64_t bx, uint64_t by, void* dst, uint16_t extent[3]) {
  const size_t es = dtype_size(L.dtype);
  const uint64_t x0 = bx * sok::kBrickX, y0 = by * sok::kBrickY;
  assert(x0 < L.dims_x && y0 < L.dims_y && L.depth >= 1 && L.depth <= sok::kBrickZ);
  const uint64_t ex = std::min<uint64_t>(sok::kBrickX, L.dims_x - x0);
  const uint64_t ey = std::min<uint64_t>(sok::kBrickY, L.dims_y - y0);
  extent[0] = uint16_t(ex);
  extent[1] = uint16_t(ey);
  extent[2] = uint16_t(L.depth);
  const auto* src = static_cast<const unsigned char*>(L.data);
  auto* out = static_cast<unsigned char*>(dst);
  const size_t row = sok::kBrickX * es, slice = sok::kBrickY * row;
  for (uint32_t z = 0; z < L.depth; ++z) {
    for (uint32_t y = 0; y < sok::kBrickY; ++y) {
      unsigned char* d = out + (uint64_t(z) * sok::kBrickY + y) * row;
      if (y >= ey) {  // replicate the last row of the extent, already written
        std::memcpy(d, out + (uint64_t(z) * sok::kBrickY + ey - 1) * row, row);
        continue;
      }
      const unsigned char* s = src + ((uint64_t(z) * L.dims_y + (y0 + y)) * L.dims_x + x0) * es;
      std::memcpy(d, s, ex * es);
      for (uint64_t x = ex; x < sok::kBrickX; ++x) std::memcpy(d + x * es, d + (ex - 1) * es, es);
    }
  }
  // Slices past the depth repeat the last one.
  for (uint32_t z = L.depth; z < sok::kBrickZ; ++z) std::memcpy(out + z * slice, out + (L.depth - 1) * slice, slice);
}

namespace {

// The stored values s in [lo, hi] whose physical value p(s) = s * scale + offset lies in the
// band, as an interval [a, b] (false when there is none). p is monotonic in s (rounding keeps it
// so), hence so are the one-sided tests p(s) >= band.lo and p(s) <= band.hi, and each boundary
// is found exactly by bisection: no per-voxel floating point in the count that follows.
template <typename T>
bool band_interval(T lo, T hi, double scale, double offset, const EmptyBand& band, T& a, T& b) {
  const auto p = [&](T v) { return double(v) * scale + offset; };
  const auto above_lo = [&](T v) { return p(v) >= band.lo; };
  const auto below_hi = [&](T v) { return p(v) <= band.hi; };
  // First s in [from, to] where a false..true predicate turns true (to + 1 if never). 128 bits:
  // to + 1 and lo - 1 exist for every 64-bit T.
  using Wide = __int128;
  auto first_true = [&](auto pred, Wide from, Wide to) {
    Wide end = to + 1;
    while (from < end) {
      const Wide mid = from + (end - from) / 2;
      if (pred(T(mid)))
        end = mid;
      else
        from = mid + 1;
    }
    return from;
  };
  const auto not_ = [](auto f) { return [f](T v) { return !f(v); }; };
  Wide first, last;  // in band: first <= s <= last
  if (scale > 0) {
    first = first_true(above_lo, Wide(lo), Wide(hi));
    last = first_true(not_(below_hi), Wide(lo), Wide(hi)) - 1;
  } else if (scale < 0) {
    first = first_true(below_hi, Wide(lo), Wide(hi));
    last = first_true(not_(above_lo), Wide(lo), Wide(hi)) - 1;
  } else {
    if (!(above_lo(lo) && below_hi(lo))) return false;
    first = Wide(lo), last = Wide(hi);
  }
  if (first > Wide(hi) || last < Wide(lo) || first > last) return false;
  a = T(first);
  b = T(last);
  return true;
}

// Min, max and sum over the brick's extent, in the native type. Row sums in integers are exact
// (64 values: 32 bits hold them for 8- and 16-bit types, the lanes the compiler vectorises; else
// 64), then accumulated in double in row order.
// Results go through locals: references could alias v and keep the loop from vectorising.
template <typename T>
SOKUDO_TARGET_CLONES void integer_stats(const T* v, const uint16_t ext[3], T& lo_out, T& hi_out, double& sum_out) {
  T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
  double sum = 0;
  using Wide = std::conditional_t<std::is_signed_v<T>, int64_t, uint64_t>;
  using Narrow = std::conditional_t<std::is_signed_v<T>, int32_t, uint32_t>;
  using Acc = std::conditional_t<sizeof(T) <= 2, Narrow, Wide>;
  for (uint32_t z = 0; z < ext[2]; ++z)
    for (uint32_t y = 0; y < ext[1]; ++y) {
      const T* row = v + (size_t(z) * sok::kBrickY + y) * sok::kBrickX;
      Acc rs = 0;
      for (uint32_t x = 0; x < ext[0]; ++x) {
        lo = std::min(lo, row[x]);
        hi = std::max(hi, row[x]);
        if constexpr (sizeof(T) < 8)
          rs += Acc(row[x]);
        else
          sum += double(row[x]);
      }
      if constexpr (sizeof(T) < 8) sum += double(rs);
    }
  lo_out = lo;
  hi_out = hi;
  sum_out = sum;
}

// Whether every element of the brick has v[0]'s bit pattern: blocks of 256 without an early exit
// inside, so the compiler vectorises them (an all-zero brick is scanned at memory speed).
template <typename U>
SOKUDO_TARGET_CLONES bool all_bits_equal(const U* v) {
  static_assert(std::is_unsigned_v<U> && sok::kBrickVoxels % 256 == 0);
  const U first = v[0];
  for (size_t i = 0; i < sok::kBrickVoxels; i += 256) {
    U diff = 0;
    for (size_t k = 0; k < 256; ++k) diff |= U(v[i + k] ^ first);
    if (diff) return false;
  }
  return true;
}

template <typename T>
bool brick_is_constant(const T* v) {
  using U = std::conditional_t<
      sizeof(T) == 1, uint8_t,
      std::conditional_t<sizeof(T) == 2, uint16_t, std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>>>;
  static_assert(sizeof(U) == sizeof(T));
  return all_bits_equal(reinterpret_cast<const U*>(v));
}

// Voxels of the extent outside [a, b].
template <typename T>
SOKUDO_TARGET_CLONES uint32_t count_outside(const T* v, const uint16_t ext[3], T a, T b) {
  uint32_t occ = 0;
  for (uint32_t z = 0; z < ext[2]; ++z)
    for (uint32_t y = 0; y < ext[1]; ++y) {
      const T* row = v + (size_t(z) * sok::kBrickY + y) * sok::kBrickX;
      for (uint32_t x = 0; x < ext[0]; ++x) occ += uint32_t((row[x] < a) | (row[x] > b));
    }
  return occ;
}

// Integer stored types: statistics in the native type, the band test on min and max only
// (physical = s * scale + offset is monotonic in s), occupied counted against thresholds found
// exactly in the stored domain.
template <typename T>
BrickStats classify_integer(const T* v, const uint16_t ext[3], double scale, double offset, const EmptyBand& band) {
  BrickStats st;
  T lo, hi;
  double sum;
  integer_stats(v, ext, lo, hi, sum);
  const uint64_t count = uint64_t(ext[0]) * ext[1] * ext[2];
  const double pa = double(lo) * scale + offset, pb = double(hi) * scale + offset;
  st.min = std::min(pa, pb);
  st.max = std::max(pa, pb);
  st.mean = (sum / double(count)) * scale + offset;
  st.sum_for_fill = st.mean * double(count);
  st.count_for_fill = count;
  const auto in_band = [&](T s) {
    const double p = double(s) * scale + offset;
    return p >= band.lo && p <= band.hi;
  };
  if (!band.enabled) {
    st.occupied = uint32_t(count);
  } else if (in_band(lo) && in_band(hi)) {
    st.occupied = 0;
    st.state = sok::BrickState::kEmpty;
    return st;
  } else {
    // The stored values in the band form an interval [a, b]: count by integer compares.
    T a = 0, b = 0;
    const bool any = band_interval<T>(lo, hi, scale, offset, band, a, b);
    st.occupied = any ? count_outside(v, ext, a, b) : uint32_t(count);
  }
  // Constant: the extent's min equals its max, and the padding around it repeats that value.
  if (lo == hi && brick_is_constant(v)) {
    st.state = sok::BrickState::kConstant;
    std::memcpy(&st.constant_bits, &v[0], sizeof(T));
  }
  return st;
}

// Float stored types (f16 included): in double, NaN and Inf excluded from the statistics.
template <typename T, bool kHalf>
BrickStats classify_float(const T* v, const uint16_t ext[3], double scale, double offset, const EmptyBand& band) {
  BrickStats st;
  double lo = INFINITY, hi = -INFINITY, sum = 0;
  uint64_t finite = 0;
  uint32_t occupied = 0;
  bool all_in_band = band.enabled;
  for (uint32_t z = 0; z < ext[2]; ++z)
    for (uint32_t y = 0; y < ext[1]; ++y) {
      const T* row = v + (size_t(z) * sok::kBrickY + y) * sok::kBrickX;
      for (uint32_t x = 0; x < ext[0]; ++x) {
        double p;
        if constexpr (kHalf)
          p = double(half_to_float(row[x]));
        else
          p = double(row[x]);
        p = p * scale + offset;
        if (band.enabled) {
          if (!(p >= band.lo && p <= band.hi)) {  // NaN is never in the band
            ++occupied;
            all_in_band = false;
          }
        } else {
          ++occupied;
        }
        if (!std::isfinite(p)) continue;
        lo = std::min(lo, p);
        hi = std::max(hi, p);
        sum += p;
        ++finite;
      }
    }
  st.occupied = occupied;
  if (finite) {
    st.min = lo;
    st.max = hi;
    st.mean = sum / double(finite);
  } else {
    st.min = st.max = st.mean = NAN;
  }
  st.sum_for_fill = sum;
  st.count_for_fill = finite;
  if (all_in_band) {
    st.state = sok::BrickState::kEmpty;
  } else if (brick_is_constant(v)) {
    st.state = sok::BrickState::kConstant;
    std::memcpy(&st.constant_bits, &v[0], sizeof(T));
  }
  return st;
}

}  // namespace

BrickStats classify_brick(const void* brick, DType stored, const uint16_t extent[3], double scale, double offset,
                          const EmptyBand& band) {
  switch (stored) {
    case DType::kU8:
      return classify_integer(static_cast<const uint8_t*>(brick), extent, scale, offset, band);
    case DType::kI8:
      return classify_integer(static_cast<const int8_t*>(brick), extent, scale, offset, band);
    case DType::kU16:
      return classify_integer(static_cast<const uint16_t*>(brick), extent, scale, offset, band);
    case DType::kI16:
      return classify_integer(static_cast<const int16_t*>(brick), extent, scale, offset, band);
    case DType::kU32:
      return classify_integer(static_cast<const uint32_t*>(brick), extent, scale, offset, band);
    case DType::kI32:
      return classify_integer(static_cast<const int32_t*>(brick), extent, scale, offset, band);
    case DType::kU64:
      return classify_integer(static_cast<const uint64_t*>(brick), extent, scale, offset, band);
    case DType::kI64:
      return classify_integer(static_cast<const int64_t*>(brick), extent, scale, offset, band);
    case DType::kF16:
      return classify_float<uint16_t, true>(static_cast<const uint16_t*>(brick), extent, scale, offset, band);
    case DType::kF32:
      return classify_float<float, false>(static_cast<const float*>(brick), extent, scale, offset, band);
    case DType::kF64:
      return classify_float<double, false>(static_cast<const double*>(brick), extent, scale, offset, band);
  }
  return {};
}

}  // namespace sokudo
