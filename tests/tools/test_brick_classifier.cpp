// The brick classifier and the LOD reduction in process, against brute-force references written
// here (one double per voxel, the documented rules): occupied counts, states and statistics of
// random bricks under random bands and scalings (negative and zero scales, bands inside, across
// and outside the brick's range, full integer ranges), and the 2x2x2 integer mean with its
// half-to-even rounding on negative sums.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "tools/brick_classifier.h"
#include "tools/lod_pyramid.h"

namespace sokudo {
namespace {

template <typename T>
constexpr DType dtype_for() {
  if constexpr (std::is_same_v<T, uint8_t>)
    return DType::kU8;
  else if constexpr (std::is_same_v<T, int8_t>)
    return DType::kI8;
  else if constexpr (std::is_same_v<T, uint16_t>)
    return DType::kU16;
  else if constexpr (std::is_same_v<T, int16_t>)
    return DType::kI16;
  else if constexpr (std::is_same_v<T, uint32_t>)
    return DType::kU32;
  else
    return DType::kI32;
}

template <typename T>
std::vector<T> random_brick(std::mt19937_64& rng, T lo, T hi) {
  std::vector<T> v(sok::kBrickVoxels);
  using Wide = std::conditional_t<std::is_signed_v<T>, int64_t, uint64_t>;
  std::uniform_int_distribution<Wide> d{Wide(lo), Wide(hi)};
  for (auto& x : v) x = T(d(rng));
  return v;
}

template <typename T>
void check_brick(const std::vector<T>& v, const uint16_t ext[3], double scale, double offset, const EmptyBand& band,
                 DType dt, const std::string& what) {
  const BrickStats st = classify_brick(v.data(), dt, ext, scale, offset, band);
  uint32_t occupied = 0;
  double lo = INFINITY, hi = -INFINITY;
  bool all_in = true;
  for (uint32_t z = 0; z < ext[2]; ++z)
    for (uint32_t y = 0; y < ext[1]; ++y)
      for (uint32_t x = 0; x < ext[0]; ++x) {
        const double p = double(v[(size_t(z) * sok::kBrickY + y) * sok::kBrickX + x]) * scale + offset;
        const bool in = band.enabled && p >= band.lo && p <= band.hi;
        occupied += in ? 0 : 1;
        all_in &= in;
        lo = std::min(lo, p);
        hi = std::max(hi, p);
      }
  SCOPED_TRACE(what);
  EXPECT_EQ(st.min, lo);
  EXPECT_EQ(st.max, hi);
  if (all_in) {
    EXPECT_EQ(st.state, sok::BrickState::kEmpty);
  } else {
    EXPECT_NE(st.state, sok::BrickState::kEmpty);
    EXPECT_EQ(st.occupied, occupied);
  }
}

template <typename T>
void classify_many(DType dt, T lo, T hi, uint32_t seed) {
  std::mt19937_64 rng(seed);
  const double scales[] = {1.0, 0.37, -2.5, 0.0, 1e-3};
  for (int i = 0; i < 60; ++i) {
    // Bricks of a narrow or the full range, full or clipped extents.
    const T a = i % 3 == 0 ? lo : T(lo / 4), b = i % 3 == 0 ? hi : T(hi / 4);
    auto v = random_brick<T>(rng, std::min(a, b), std::max(a, b));
    const uint16_t full[3] = {64, 32, 32}, clipped[3] = {17, 5, 3};
    const double scale = scales[i % 5], offset = double(i) - 20;
    // The band from the brick's own physical values: a quantile range, so it cuts the brick.
    std::vector<double> p;
    for (size_t k = 0; k < 512; ++k) p.push_back(double(v[k * 128]) * scale + offset);
    std::sort(p.begin(), p.end());
    const EmptyBand bands[] = {{true, p[100], p[400]},       {true, -INFINITY, p[256]}, {true, p[300], INFINITY},
                               {true, p[0] - 1, p[511] + 1}, {true, 1e300, 1e301},      {false, 0, 0}};
    for (const EmptyBand& band : bands)
      for (const uint16_t* ext : {full, clipped})
        check_brick(v, ext, scale, offset, band, dt,
                    std::string(dtype_name(dt)) + " brick " + std::to_string(i) + " scale " + std::to_string(scale) +
                        " band " + std::to_string(band.lo) + ".." + std::to_string(band.hi) + " ext " +
                        std::to_string(ext[0]));
  }
}

TEST(BrickClassifier, OccupiedCountsAndStatesMatchABruteForceReference) {
  classify_many<uint8_t>(DType::kU8, 0, 255, 1);
  classify_many<int8_t>(DType::kI8, -128, 127, 2);
  classify_many<uint16_t>(DType::kU16, 0, 65535, 3);
  classify_many<int16_t>(DType::kI16, -32768, 32767, 4);
  classify_many<uint32_t>(DType::kU32, 0, std::numeric_limits<uint32_t>::max(), 5);
  classify_many<int64_t>(DType::kI64, std::numeric_limits<int64_t>::lowest(), std::numeric_limits<int64_t>::max(), 6);
  classify_many<uint64_t>(DType::kU64, 0, std::numeric_limits<uint64_t>::max(), 7);
}

// reduce_slices' mean of 2x2x2 integers: round half to even of the exact mean (nearbyint in
// the default rounding mode), also for negative sums, and clamped-to-edge children at odd sizes.
template <typename T>
void lod_mean_matches(uint32_t seed) {
  std::mt19937_64 rng(seed);
  const uint64_t nx = 9, ny = 7;
  const uint32_t nz = 3;
  std::vector<T> in(nx * ny * nz);
  using Wide = std::conditional_t<std::is_signed_v<T>, int64_t, uint64_t>;
  std::uniform_int_distribution<Wide> d{Wide(std::numeric_limits<T>::lowest()), Wide(std::numeric_limits<T>::max())};
  for (auto& x : in) x = T(d(rng));
  for (size_t i = 0; i < 40; ++i)
    in[i] = T(i % 3 == 0 ? std::numeric_limits<T>::lowest() : (i % 3 == 1 ? 1 : 2));  // ties
  const uint64_t ox = 5, oy = 4, oz = 2;
  std::vector<T> out(ox * oy * oz);
  reduce_slices(dtype_for<T>(), sok::LodFilter::kMean, in.data(), nx, ny, nz, out.data());
  for (uint64_t z = 0; z < oz; ++z)
    for (uint64_t y = 0; y < oy; ++y)
      for (uint64_t x = 0; x < ox; ++x) {
        double sum = 0;
        int n = 0;
        for (uint64_t c = 2 * z; c < std::min<uint64_t>(2 * z + 2, nz); ++c)
          for (uint64_t b = 2 * y; b < std::min<uint64_t>(2 * y + 2, ny); ++b)
            for (uint64_t a = 2 * x; a < std::min<uint64_t>(2 * x + 2, nx); ++a, ++n)
              sum += double(in[(c * ny + b) * nx + a]);
        EXPECT_EQ(double(out[(z * oy + y) * ox + x]), std::nearbyint(sum / n)) << x << "," << y << "," << z;
      }
}

TEST(LodReduction, IntegerMeansRoundHalfToEvenLikeTheReference) {
  lod_mean_matches<uint8_t>(1);
  lod_mean_matches<int8_t>(2);
  lod_mean_matches<uint16_t>(3);
  lod_mean_matches<int16_t>(4);
  lod_mean_matches<uint32_t>(5);
  lod_mean_matches<int32_t>(6);
}

}  // namespace
}  // namespace sokudo
