#include "tools/lod_pyramid.h"

#include <tbb/parallel_for.h>

#include <cassert>
#include <cmath>
#include <limits>
#include <cstring>

#include "formats/archive/target_clones.h"

namespace sokudo {

void level_dims(const uint64_t dims0[3], uint32_t level, uint64_t out[3]) {
  for (int a = 0; a < 3; ++a) {
    uint64_t d = dims0[a];
    for (uint32_t l = 0; l < level; ++l) d = (d + 1) / 2;
    out[a] = d;
  }
}

uint32_t level_count(const uint64_t dims0[3]) {
  uint64_t d[3] = {dims0[0], dims0[1], dims0[2]};
  uint32_t levels = 1;
  while (d[0] > sok::kBrickX || d[1] > sok::kBrickY || d[2] > sok::kBrickZ) {
    for (auto& v : d) v = (v + 1) / 2;
    ++levels;
  }
  return levels;
}

namespace {

template <typename T, bool kHalf>
inline double ld(const T* p, uint64_t i) {
  if constexpr (kHalf)
    return half_to_float(p[i]);
  else
    return double(p[i]);
}

// Stores v with the stored type's rounding (half to even, saturating) without a per-voxel switch.
template <typename T, bool kHalf>
inline T to_stored(double v) {
  if constexpr (kHalf) {
    return float_to_half(float(v));
  } else if constexpr (std::is_floating_point_v<T>) {
    return T(v);
  } else {
    if (std::isnan(v)) return T(0);
    v = std::nearbyint(v);
    if (v <= double(std::numeric_limits<T>::lowest())) return std::numeric_limits<T>::lowest();
    if (v >= double(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
    return T(v);
  }
}

// The interior of one output row: all eight children of each of its first `n` voxels exist and
// none is NaN. Max and mean are separate loops so each vectorises.
template <typename T, bool kHalf>
SOKUDO_TARGET_CLONES void reduce_interior(bool is_max, const T* r00, const T* r01, const T* r10, const T* r11,
                                          uint64_t n, T* dst) {
  if (is_max) {
    for (uint64_t x = 0; x < n; ++x) {
      const uint64_t i = 2 * x;
      // Left to right, as std::max({...}) does: the first of equal values (-0 before +0) wins.
      T m = r00[i];
      for (T v : {r00[i + 1], r01[i], r01[i + 1], r10[i], r10[i + 1], r11[i], r11[i + 1]}) m = std::max(m, v);
      dst[x] = m;
    }
    return;
  }
  for (uint64_t x = 0; x < n; ++x) {
    const uint64_t i = 2 * x;
    if constexpr (std::is_integral_v<T> && sizeof(T) <= 4) {
      // The exact sum in integers (32 bits for 8- and 16-bit types, |sum| < 2^20: lanes the
      // compiler vectorises; else 64), divided by 8 rounding half to even: the same value as
      // nearbyint(double sum / 8) (both exact: |sum| < 2^35), without libm.
      using Acc = std::conditional_t<sizeof(T) <= 2, int32_t, int64_t>;
      const Acc s = Acc(r00[i]) + Acc(r00[i + 1]) + Acc(r01[i]) + Acc(r01[i + 1]) + Acc(r10[i]) + Acc(r10[i + 1]) +
                    Acc(r11[i]) + Acc(r11[i + 1]);
      const Acc floor8 = s >> 3, rem = s & 7;  // arithmetic shift: floor, also for s < 0
      dst[x] = T(floor8 + Acc((rem > 4) | ((rem == 4) & (floor8 & 1))));
    } else {
      const double sum = double(r00[i]) + double(r00[i + 1]) + double(r01[i]) + double(r01[i + 1]) + double(r10[i]) +
                         double(r10[i + 1]) + double(r11[i]) + double(r11[i + 1]);
      dst[x] = to_stored<T, kHalf>(sum / 8.0);
    }
  }
}

template <typename T, bool kHalf>
void reduce_typed(sok::LodFilter filter, const T* in, uint64_t nx, uint64_t ny, uint32_t nz, T* out) {
  const uint64_t ox = (nx + 1) / 2, oy = (ny + 1) / 2, oz = (nz + 1) / 2;
  constexpr bool kCanBeNan = kHalf || std::is_floating_point_v<T>;
  const bool is_max = filter == sok::LodFilter::kMax;
  tbb::parallel_for(tbb::blocked_range<uint64_t>(0, oz * oy), [&](const tbb::blocked_range<uint64_t>& r) {
    for (uint64_t row = r.begin(); row != r.end(); ++row) {
      const uint64_t z = row / oy, y = row % oy;
      T* dst = out + row * ox;
      const uint64_t z1 = std::min<uint64_t>(2 * z + 2, nz), y1 = std::min<uint64_t>(2 * y + 2, ny);
      const bool full_zy = z1 - 2 * z == 2 && y1 - 2 * y == 2;
      const T* r00 = in + ((2 * z) * ny + 2 * y) * nx;
      const uint64_t full_x = nx / 2;  // output columns whose two x children exist
      uint64_t x = 0;
      if (full_zy && !kCanBeNan) {
        // Interior: all eight children exist and none is NaN.
        const T* r01 = r00 + nx;
        const T* r10 = r00 + ny * nx;
        const T* r11 = r10 + nx;
        reduce_interior<T, kHalf>(is_max, r00, r01, r10, r11, full_x, dst);
        x = full_x;
      }
      for (; x < ox; ++x) {
        double acc = is_max ? -INFINITY : 0.0;
        uint32_t n = 0;
        for (uint64_t dz = 2 * z; dz < z1; ++dz)
          for (uint64_t dy = 2 * y; dy < y1; ++dy)
            for (uint64_t dx = 2 * x; dx < std::min<uint64_t>(2 * x + 2, nx); ++dx) {
              const double v = ld<T, kHalf>(in, (dz * ny + dy) * nx + dx);
              if (kCanBeNan && std::isnan(v)) continue;
              if (is_max)
                acc = std::max(acc, v);
              else
                acc += v;
              ++n;
            }
        dst[x] = to_stored<T, kHalf>(n == 0 ? NAN : (is_max ? acc : acc / n));
      }
    }
  });
}

}  // namespace

void reduce_slices(DType t, sok::LodFilter f, const void* in, uint64_t nx, uint64_t ny, uint32_t nz, void* out) {
  switch (t) {
    case DType::kU8:
      return reduce_typed<uint8_t, false>(f, static_cast<const uint8_t*>(in), nx, ny, nz, static_cast<uint8_t*>(out));
    case DType::kI8:
      return reduce_typed<int8_t, false>(f, static_cast<const int8_t*>(in), nx, ny, nz, static_cast<int8_t*>(out));
    case DType::kU16:
      return reduce_typed<uint16_t, false>(f, static_cast<const uint16_t*>(in), nx, ny, nz,
                                           static_cast<uint16_t*>(out));
    case DType::kF16:
      return reduce_typed<uint16_t, true>(f, static_cast<const uint16_t*>(in), nx, ny, nz, static_cast<uint16_t*>(out));
    case DType::kI16:
      return reduce_typed<int16_t, false>(f, static_cast<const int16_t*>(in), nx, ny, nz, static_cast<int16_t*>(out));
    case DType::kU32:
      return reduce_typed<uint32_t, false>(f, static_cast<const uint32_t*>(in), nx, ny, nz,
                                           static_cast<uint32_t*>(out));
    case DType::kI32:
      return reduce_typed<int32_t, false>(f, static_cast<const int32_t*>(in), nx, ny, nz, static_cast<int32_t*>(out));
    case DType::kU64:
      return reduce_typed<uint64_t, false>(f, static_cast<const uint64_t*>(in), nx, ny, nz,
                                           static_cast<uint64_t*>(out));
    case DType::kI64:
      return reduce_typed<int64_t, false>(f, static_cast<const int64_t*>(in), nx, ny, nz, static_cast<int64_t*>(out));
    case DType::kF32:
      return reduce_typed<float, false>(f, static_cast<const float*>(in), nx, ny, nz, static_cast<float*>(out));
    case DType::kF64:
      return reduce_typed<double, false>(f, static_cast<const double*>(in), nx, ny, nz, static_cast<double*>(out));
  }
}

LodCascade::LodCascade(DType t, sok::LodFilter filter, const uint64_t dims0[3], uint32_t levels, Emit emit)
    : t_(t), filter_(filter), emit_(std::move(emit)) {
  levels_.resize(levels);
  for (uint32_t l = 0; l < levels; ++l) {
    level_dims(dims0, l, levels_[l].dims);
    if (l >= 1) levels_[l].layer.resize(levels_[l].dims[0] * levels_[l].dims[1] * sok::kBrickZ * dtype_size(t));
  }
}

uint64_t LodCascade::bytes_held() const {
  uint64_t b = scratch_.capacity();
  for (const auto& l : levels_) b += l.layer.capacity();
  return b;
}

void LodCascade::push(uint32_t level, uint64_t z0, uint32_t depth, const void* data) {
  if (level + 1 >= levels_.size()) return;
  Level& in = levels_[level];
  Level& out = levels_[level + 1];
  assert(z0 % 2 == 0);
  const uint32_t half = (depth + 1) / 2;
  const size_t es = dtype_size(t_);
  const uint64_t slice = out.dims[0] * out.dims[1] * es;
  if (out.filled == 0) out.z0 = z0 / 2;
  assert(out.z0 + out.filled == z0 / 2 && out.filled + half <= sok::kBrickZ);
  reduce_slices(t_, filter_, data, in.dims[0], in.dims[1], depth, out.layer.data() + out.filled * slice);
  out.filled += half;
  const bool volume_done = out.z0 + out.filled == out.dims[2];
  if (out.filled == sok::kBrickZ || volume_done) {
    const uint64_t oz0 = out.z0;
    const uint32_t od = out.filled;
    out.filled = 0;
    emit_(level + 1, oz0, od, out.layer.data());
    push(level + 1, oz0, od, out.layer.data());
  }
}

}  // namespace sokudo
