#include "tools/brick_classifier.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>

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
  const size_t row = sok::kBrickX * es;
  for (uint32_t z = 0; z < sok::kBrickZ; ++z) {
    const uint64_t sz = std::min<uint64_t>(z, L.depth - 1);
    for (uint32_t y = 0; y < sok::kBrickY; ++y) {
      unsigned char* d = out + (uint64_t(z) * sok::kBrickY + y) * row;
      if (z >= L.depth || y >= ey) {  // replicate the nearest edge row already written
        const uint64_t ny = std::min<uint64_t>(y, ey - 1);
        const unsigned char* s = out + (sz * sok::kBrickY + ny) * row;
        std::memcpy(d, s, row);
        continue;
      }
      const unsigned char* s = src + ((sz * L.dims_y + (y0 + y)) * L.dims_x + x0) * es;
      std::memcpy(d, s, ex * es);
      for (uint64_t x = ex; x < sok::kBrickX; ++x) std::memcpy(d + x * es, d + (ex - 1) * es, es);
    }
  }
}

namespace {

template <typename T>
BrickStats classify_typed(const T* v, const uint16_t ext[3], double scale, double offset, const EmptyBand& band,
                          DType stored) {
  BrickStats st;
  // Constant test on bits over the whole payload (padding repeats edge voxels).
  bool constant = true;
  for (size_t i = 1; i < sok::kBrickVoxels && constant; ++i) constant = std::memcmp(&v[i], &v[0], sizeof(T)) == 0;
  double lo = INFINITY, hi = -INFINITY, sum = 0;
  uint64_t finite = 0;
  uint32_t occupied = 0;
  bool all_in_band = band.enabled;
  for (uint32_t z = 0; z < ext[2]; ++z)
    for (uint32_t y = 0; y < ext[1]; ++y) {
      const T* row = v + (size_t(z) * sok::kBrickY + y) * sok::kBrickX;
      for (uint32_t x = 0; x < ext[0]; ++x) {
        double p;
        if constexpr (std::is_same_v<T, uint16_t>) {
          p = stored == DType::kF16 ? double(half_to_float(row[x])) : double(row[x]);
        } else {
          p = double(row[x]);
        }
        p = p * scale + offset;
        if (band.enabled) {
          const bool in = p >= band.lo && p <= band.hi;  // NaN is never in the band
          if (!in) {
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
  } else if (constant) {
    st.state = sok::BrickState::kConstant;
    std::memcpy(&st.constant_bits, &v[0], sizeof(T));
  }
  return st;
}

}  // namespace

BrickStats classify_brick(const void* brick, DType stored, const uint16_t extent[3], double scale, double offset,
                          const EmptyBand& band) {
  switch (stored) {
    case DType::kU8: return classify_typed(static_cast<const uint8_t*>(brick), extent, scale, offset, band, stored);
    case DType::kI8: return classify_typed(static_cast<const int8_t*>(brick), extent, scale, offset, band, stored);
    case DType::kU16:
    case DType::kF16: return classify_typed(static_cast<const uint16_t*>(brick), extent, scale, offset, band, stored);
    case DType::kI16: return classify_typed(static_cast<const int16_t*>(brick), extent, scale, offset, band, stored);
    case DType::kU32: return classify_typed(static_cast<const uint32_t*>(brick), extent, scale, offset, band, stored);
    case DType::kI32: return classify_typed(static_cast<const int32_t*>(brick), extent, scale, offset, band, stored);
    case DType::kU64: return classify_typed(static_cast<const uint64_t*>(brick), extent, scale, offset, band, stored);
    case DType::kI64: return classify_typed(static_cast<const int64_t*>(brick), extent, scale, offset, band, stored);
    case DType::kF32: return classify_typed(static_cast<const float*>(brick), extent, scale, offset, band, stored);
    case DType::kF64: return classify_typed(static_cast<const double*>(brick), extent, scale, offset, band, stored);
  }
  return {};
}

}  // namespace sokudo
