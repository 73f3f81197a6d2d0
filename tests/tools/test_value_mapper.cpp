// ValueMapper's fast kernels against the general path (map_values, one value at a time in
// double): the same stored bytes and the same statistics on every source dtype x store mode,
// with and without a file scaling, windows that clamp at one end, both ends or nowhere, negative
// scales, full integer ranges, and NaN / Inf / denormal floats. Run in process, no CLI.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "tools/value_mapper.h"
#include "tools/value_table.h"

namespace sokudo {
namespace {

// n values of dtype t: every bit pattern first (small types), then random ones, then the
// extremes; floats get NaN, +-Inf, denormals and -0 too.
std::vector<unsigned char> sample(DType t, size_t n, uint32_t seed) {
  const size_t es = dtype_size(t);
  std::vector<unsigned char> v(n * es);
  std::mt19937_64 rng(seed);
  for (size_t i = 0; i < n; ++i) {
    const uint64_t bits = es <= 2 && i < (size_t(1) << (8 * es)) ? i : rng();
    std::memcpy(v.data() + i * es, &bits, es);
  }
  if (t == DType::kF32 || t == DType::kF64) {
    const double specials[] = {NAN, INFINITY, -INFINITY, 1e-310, -0.0, 1e-40, 0.5, 1234.5};
    for (size_t k = 0; k < 8 && k < n; ++k) store_from_double(t, v.data(), n - 1 - k, specials[k]);
    // Random bit patterns of floats are mostly huge or tiny: put values in a useful range too.
    for (size_t i = 0; i < n / 2; ++i) store_from_double(t, v.data(), i, double(rng() % 200000) / 7.0 - 9000.0);
  }
  return v;
}

void expect_same(const ValueMapping& m, const std::vector<unsigned char>& src, size_t n, const std::string& what) {
  std::vector<unsigned char> ref(n * dtype_size(m.stored_dtype)), got(ref.size());
  MappingStats rs;
  map_values(m, src.data(), ref.data(), n, rs);
  ValueMapper mapper(m);
  // Two threads over interleaved chunks, as the converter maps rows.
  const size_t fs = dtype_size(m.file_dtype), ss = dtype_size(m.stored_dtype), chunk = 997;
  auto work = [&](size_t first) {
    for (size_t c = first * chunk; c < n; c += 2 * chunk) {
      const size_t k = std::min(chunk, n - c);
      mapper.map(src.data() + c * fs, got.data() + c * ss, k);
    }
  };
  std::thread a(work, 0), b(work, 1);
  a.join();
  b.join();
  const MappingStats gs = mapper.take();
  SCOPED_TRACE(what + " kernel " + ValueMapper::kernel_name(mapper.kernel()));
  EXPECT_EQ(std::memcmp(ref.data(), got.data(), ref.size()), 0);
  EXPECT_EQ(gs.any_finite, rs.any_finite);
  if (rs.any_finite) {
    EXPECT_EQ(gs.value_min, rs.value_min);
    EXPECT_EQ(gs.value_max, rs.value_max);
  }
  EXPECT_EQ(gs.max_error, rs.max_error);
  EXPECT_EQ(gs.nonfinite, rs.nonfinite);
  EXPECT_EQ(gs.clamped, rs.clamped);
  // take() starts afresh.
  const MappingStats empty = mapper.take();
  EXPECT_FALSE(empty.any_finite);
  EXPECT_EQ(empty.clamped, 0u);
}

TEST(ValueMapper, EveryDtypeAndStoreModeMatchesTheGeneralPath) {
  const DType types[] = {DType::kU8,  DType::kI8,  DType::kU16, DType::kI16, DType::kU32,
                         DType::kI32, DType::kU64, DType::kI64, DType::kF32, DType::kF64};
  const StoreMode modes[] = {StoreMode::kNative, StoreMode::kU8, StoreMode::kU16, StoreMode::kF16, StoreMode::kF32};
  struct Scaling {
    double scale, offset;
  };
  const Scaling scalings[] = {{1, 0}, {0.0754, 3100.76}, {-2.5, 10}};
  struct Window {
    double lo, hi;
  };
  const Window windows[] = {{0, 12000}, {-40, 90}, {-1e6, 1e6}, {100, 100.5}};
  uint32_t seed = 1;
  for (DType t : types)
    for (StoreMode mode : modes)
      for (const Scaling& sc : scalings)
        for (const Window& w : windows) {
          const bool quantized = mode == StoreMode::kU8 || mode == StoreMode::kU16;
          if (!quantized && &w != &windows[0]) continue;  // the window only matters when quantizing
          const ValueMapping m = ValueMapping::make(t, sc.scale, sc.offset, mode, w.lo, w.hi);
          const auto src = sample(t, 70001, seed++);
          expect_same(m, src, 70001,
                      std::string(dtype_name(t)) + " mode " + std::to_string(int(mode)) + " scale " +
                          std::to_string(sc.scale) + " window " + std::to_string(w.lo) + ":" + std::to_string(w.hi));
        }
}

TEST(ValueMapper, SmallIntegerSourcesUseTheTableAndReportOnlyValuesThatOccur) {
  // u16 -> u8 over [0, 12000]: the table kernel, and the error of a volume holding only the
  // values 0..63 is the error of those values, not of the whole type's range.
  const ValueMapping m = ValueMapping::make(DType::kU16, 1, 0, StoreMode::kU8, 0, 12000);
  ValueMapper mapper(m);
  EXPECT_EQ(mapper.kernel(), ValueMapper::Kernel::kTable);
  std::vector<uint16_t> v(4096);
  for (size_t i = 0; i < v.size(); ++i) v[i] = uint16_t(i % 64);
  std::vector<uint8_t> out(v.size());
  mapper.map(v.data(), out.data(), v.size());
  const MappingStats st = mapper.take();
  EXPECT_EQ(st.value_min, 0);
  EXPECT_EQ(st.value_max, 63);
  // Stored = round(v / (12000/255)): 0 for v <= 23, 1 for 24..63 (47.06 -> 47.06 error 16.94 at 63).
  double expect = 0;
  for (int x = 0; x < 64; ++x) {
    const double s = std::nearbyint(x * 255.0 / 12000.0);
    expect = std::max(expect, std::fabs(std::nearbyint(s * 12000.0 / 255.0) - x));
  }
  EXPECT_EQ(st.max_error, expect);
  EXPECT_EQ(st.clamped, 0u);
  // Values that round above 255 clamp, counted one by one.
  std::vector<uint16_t> hi = {12000, 12300, 65535, 5};  // 12000 is exactly 255; 12300 rounds to 261
  std::vector<uint8_t> o2(hi.size());
  mapper.map(hi.data(), o2.data(), hi.size());
  EXPECT_EQ(mapper.take().clamped, 2u);
  EXPECT_EQ(o2[0], 255);
  EXPECT_EQ(o2[1], 255);
  EXPECT_EQ(o2[2], 255);
}

TEST(ValueMapper, NativeUnscaledStoresCopyAndFloatSourcesTakeTheGeneralPath) {
  EXPECT_EQ(ValueMapper(ValueMapping::make(DType::kU16, 1, 0, StoreMode::kNative, 0, 1)).kernel(),
            ValueMapper::Kernel::kCopy);
  EXPECT_EQ(ValueMapper(ValueMapping::make(DType::kI16, 0.5, 3, StoreMode::kNative, 0, 1)).kernel(),
            ValueMapper::Kernel::kTable);
  EXPECT_EQ(ValueMapper(ValueMapping::make(DType::kF32, 1, 0, StoreMode::kU8, 0, 1)).kernel(),
            ValueMapper::Kernel::kGeneral);
  // A scaling that overflows to Inf for some values: no table (it cannot count non-finite voxels).
  EXPECT_EQ(ValueTable::build(ValueMapping::make(DType::kI16, 1e305, 0, StoreMode::kF32, 0, 1)), nullptr);
}

}  // namespace
}  // namespace sokudo
