// Numerical edge cases of conversion: NaN, Inf, denormals and extremes in float input, full
// integer ranges, and the index arithmetic of volumes far past 2^32 voxels.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "formats/archive/archive_format.h"
#include "formats/archive/dtype.h"
#include "tests/support/test_support.h"
#include "tools/lod_pyramid.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

nlohmann::json info0(const std::string& archive) {
  auto r = test::run_sokudo({"info", archive, "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out)["objects"][0];
}

// 100x50x40 f32 of smooth values with NaN, +-Inf, denormals and +-FLT_MAX sprinkled in.
std::vector<float> hostile_floats(uint64_t& nonfinite) {
  std::vector<float> v(100 * 50 * 40);
  std::mt19937 rng(3);
  nonfinite = 0;
  for (size_t i = 0; i < v.size(); ++i) {
    v[i] = float(std::sin(double(i) * 0.001) * 100.0);
    switch (rng() % 97) {
      case 0:
        v[i] = std::numeric_limits<float>::quiet_NaN();
        ++nonfinite;
        break;
      case 1:
        v[i] = std::numeric_limits<float>::infinity();
        ++nonfinite;
        break;
      case 2:
        v[i] = -std::numeric_limits<float>::infinity();
        ++nonfinite;
        break;
      case 3:
        v[i] = std::numeric_limits<float>::denorm_min() * float(1 + rng() % 100);
        break;
      case 4:
        v[i] = std::numeric_limits<float>::max();
        break;
      case 5:
        v[i] = -std::numeric_limits<float>::max();
        break;
      default:
        break;
    }
  }
  return v;
}

}  // namespace

TEST(Numerics, NativeFloatKeepsNaNInfAndDenormalBitsAndCountsThem) {
  TempDir d;
  uint64_t nonfinite = 0;
  const auto v = hostile_floats(nonfinite);
  test::write_file(d.file("f.raw"), v.data(), v.size() * 4);
  auto r = test::run_sokudo(
      {"volume", d.file("f.raw"), "--dims", "100,50,40", "--dtype", "f32", "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = info0(d.file("a.sok"));
  EXPECT_EQ(o["nonfinite"].get<uint64_t>(), nonfinite);
  EXPECT_EQ(o["error_bound"], 0.0);
  EXPECT_EQ(o["value_range"][0].get<double>(), -double(std::numeric_limits<float>::max()));
  EXPECT_EQ(o["value_range"][1].get<double>(), double(std::numeric_limits<float>::max()));
  ASSERT_EQ(test::run_sokudo({"verify", d.file("a.sok"), "-q"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
  const auto out = test::read_file(d.file("out.raw"));
  ASSERT_EQ(out.size(), v.size() * 4);
  EXPECT_EQ(std::memcmp(out.data(), v.data(), out.size()), 0);
  // Coarse levels: finite where any child is finite (NaN children ignored), and extractable.
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "--level", "1", "-o", d.file("l1.raw")}).exit_code, 0);
}

TEST(Numerics, QuantizedStoresHandleNonFiniteByTheDocumentedRule) {
  TempDir d;
  uint64_t nonfinite = 0;
  const auto v = hostile_floats(nonfinite);
  test::write_file(d.file("f.raw"), v.data(), v.size() * 4);
  for (const char* store : {"u8", "u16", "f16"}) {
    std::vector<std::string> args = {"volume",  d.file("f.raw"), "--dims", "100,50,40",     "--dtype", "f32",
                                     "--store", store,           "-o",     d.file("a.sok"), "-q"};
    if (std::string(store) != "f16") {
      args.push_back("--window");
      args.push_back("-100:100");
    }
    auto r = test::run_sokudo(args);
    ASSERT_EQ(r.exit_code, 0) << store << r.err;
    const auto o = info0(d.file("a.sok"));
    EXPECT_EQ(o["nonfinite"].get<uint64_t>(), nonfinite) << store;
    EXPECT_GT(o["clamped"].get<uint64_t>(), 0u) << store;  // the +-FLT_MAX voxels
    EXPECT_TRUE(std::isfinite(o["error_bound"].get<double>())) << store;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
    const auto out = test::read_file(d.file("out.raw"));
    const float* w = reinterpret_cast<const float*>(out.data());
    for (size_t i = 0; i < v.size(); ++i) {
      if (std::isnan(v[i])) {
        if (std::string(store) == "f16")
          ASSERT_TRUE(std::isnan(w[i]));
        else
          ASSERT_EQ(w[i], -100.f) << i;  // NaN -> stored 0 -> the window's low end
      } else if (std::isinf(v[i])) {
        if (std::string(store) == "f16")
          ASSERT_EQ(w[i], v[i]);
        else
          ASSERT_EQ(w[i], v[i] > 0 ? 100.f : -100.f) << i;
      }
    }
  }
}

TEST(Numerics, FullIntegerRangesRoundTripAndQuantizeWithinTheBound) {
  TempDir d;
  std::vector<int32_t> v(64 * 32 * 40);
  for (size_t i = 0; i < v.size(); ++i) {
    v[i] = i % 3 == 0   ? std::numeric_limits<int32_t>::min()
           : i % 3 == 1 ? std::numeric_limits<int32_t>::max()
                        : int32_t(i * 2654435761u);
  }
  test::write_file(d.file("i.raw"), v.data(), v.size() * 4);
  ASSERT_EQ(
      test::run_sokudo({"volume", d.file("i.raw"), "--dims", "64,32,40", "--dtype", "i32", "-o", d.file("a.sok"), "-q"})
          .exit_code,
      0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("o.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("o.raw")), test::read_file(d.file("i.raw")));
  ASSERT_EQ(test::run_sokudo({"volume", d.file("i.raw"), "--dims", "64,32,40", "--dtype", "i32", "--store", "u16",
                              "--window", "-2147483648:2147483647", "-o", d.file("q.sok"), "-q"})
                .exit_code,
            0);
  const double bound = info0(d.file("q.sok"))["error_bound"];
  const double half_step = 4294967295.0 / 65535.0 / 2;
  EXPECT_LE(bound, half_step + 1);  // +1: extraction rounds to the integer source type
  ASSERT_EQ(test::run_sokudo({"extract", d.file("q.sok"), "-o", d.file("qo.raw")}).exit_code, 0);
  auto p = test::run_python("volume_reference.py", {"maxerr", d.file("i.raw"), "i32", d.file("qo.raw"), "i32"});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_LE(std::strtod(p.out.c_str(), nullptr), bound);
}

TEST(Numerics, LevelArithmeticIsExactFarPastTwoToTheThirtyTwoVoxels) {
  // Independent reference: repeated ceil-halving in 64-bit until one brick holds the level.
  struct Case {
    uint64_t d[3];
  };
  for (const Case& c : {Case{{1062, 2664, 2664}}, Case{{65536, 65536, 8}}, Case{{2144, 2176, 2176}}, Case{{1, 1, 1}},
                        Case{{4294967296ull + 3, 1, 1}}}) {
    uint64_t ref[3] = {c.d[0], c.d[1], c.d[2]};
    uint32_t levels = 1;
    while (ref[0] > 64 || ref[1] > 32 || ref[2] > 32) {
      for (auto& x : ref) x = x / 2 + x % 2;
      ++levels;
    }
    EXPECT_EQ(level_count(c.d), levels);
    uint64_t last[3];
    level_dims(c.d, levels - 1, last);
    EXPECT_EQ(last[0], ref[0]);
    EXPECT_EQ(last[1], ref[1]);
    EXPECT_EQ(last[2], ref[2]);
    // Brick count of level 0, computed without 32-bit intermediates.
    const unsigned __int128 bricks =
        (unsigned __int128)((c.d[0] + 63) / 64) * ((c.d[1] + 31) / 32) * ((c.d[2] + 31) / 32);
    EXPECT_LT(bricks, (unsigned __int128)1 << 64);
  }
  const uint64_t coral[3] = {1062, 2664, 2664};
  EXPECT_GT(coral[0] * coral[1] * coral[2], uint64_t(1) << 32);
}

TEST(Numerics, FullU16AndF32RangesQuantizeWithinTheirBounds) {
  TempDir d;
  // Every u16 value once (64x32x32 = 65536 voxels).
  std::vector<uint16_t> u(65536);
  for (size_t i = 0; i < u.size(); ++i) u[i] = uint16_t(i * 40503u);  // odd multiplier: a permutation
  test::write_file(d.file("u.raw"), u.data(), u.size() * 2);
  // f32 over its whole range: +-FLT_MAX, +-FLT_MIN, denormals, zero and log-spaced magnitudes.
  std::vector<float> f(64 * 32 * 32);
  for (size_t i = 0; i < f.size(); ++i) {
    const double mag = std::pow(10.0, -45.0 + 83.5 * double(i % 4099) / 4098.0);
    f[i] = float(std::min(mag, double(std::numeric_limits<float>::max()))) * (i % 2 ? -1.f : 1.f);
  }
  f[0] = std::numeric_limits<float>::max(), f[1] = -std::numeric_limits<float>::max();
  f[2] = std::numeric_limits<float>::min(), f[3] = -std::numeric_limits<float>::min();
  f[4] = std::numeric_limits<float>::denorm_min(), f[5] = 0.f;
  test::write_file(d.file("f.raw"), f.data(), f.size() * 4);
  struct Case {
    const char* in;
    const char* dtype;
    std::vector<std::string> store;
    double max_bound;  // independent: half a step of the store over the range, or the f16 limit
  };
  const double fmax = double(std::numeric_limits<float>::max());
  const std::vector<Case> cases = {
      {"u.raw", "u16", {}, 0},
      {"u.raw", "u16", {"--store", "u8", "--window", "0:65535"}, 65535.0 / 255 / 2 + 0.5},
      {"u.raw", "u16", {"--store", "f16"}, 31},  // 65504 is f16's largest: 65535 saturates to it
      {"f.raw", "f32", {}, 0},
      {"f.raw", "f32", {"--store", "f32"}, 0},
      {"f.raw",
       "f32",
       {"--store", "u16", "--window", "-3.4028234663852886e38:3.4028234663852886e38"},
       fmax / 65535 + std::ldexp(1.0, 103)},       // + extraction's f32 rounding: half f32's step at FLT_MAX
      {"f.raw", "f32", {"--store", "f16"}, fmax},  // saturates at 65504: the bound records it
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = {"volume", d.file(c.in), "--dims",        "64,32,32", "--dtype",
                                     c.dtype,  "-o",         d.file("a.sok"), "-q"};
    args.insert(args.end(), c.store.begin(), c.store.end());
    const std::string what = std::string(c.in) + (c.store.empty() ? " native" : " " + c.store[1]);
    ASSERT_EQ(test::run_sokudo(args).exit_code, 0) << what;
    const auto o = info0(d.file("a.sok"));
    const double bound = o["error_bound"];
    EXPECT_TRUE(std::isfinite(bound)) << what;
    EXPECT_LE(bound, c.max_bound) << what;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("o.raw")}).exit_code, 0) << what;
    auto p = test::run_python("volume_reference.py", {"maxerr", d.file(c.in), c.dtype, d.file("o.raw"), c.dtype});
    ASSERT_EQ(p.exit_code, 0) << p.err;
    const double measured = std::strtod(p.out.c_str(), nullptr);
    EXPECT_LE(measured, bound) << what << ": extracted values differ by more than the recorded bound";
    if (c.max_bound == 0) {
      EXPECT_EQ(test::read_file(d.file("o.raw")), test::read_file(d.file(c.in))) << what;
    }
  }
}

// NIfTI-2 (double scl_slope / scl_inter) with full-range integers and extreme scaling: the
// physical values keep a type that holds them (f64 where f32 would overflow, underflow or merge
// neighbouring integers), extract to .nii reproduces nibabel's values exactly, and extract to
// .raw stays within the recorded bound of nibabel's get_fdata().
TEST(Numerics, NiftiScalingExtremesKeepTheirValues) {
  struct Case {
    const char* dtype;
    double slope, inter;
    const char* source;  // expected source dtype, worked out by hand from f32's limits
  };
  const std::vector<Case> cases = {
      {"i2", 1, -1024, "f32"},    // CT-like: f32 holds every value
      {"u2", -0.5, 0, "f32"},     // negative slope
      {"i2", 1e30, 0, "f32"},     // +-3.3e34: inside f32, steps of 1e30 >> f32's 2.5e27
      {"i2", 1e-30, 0, "f32"},    // +-3.3e-26: normal f32, steps of 1e-30 >> f32's 3e-33
      {"u2", 1e38, 0, "f64"},     // up to 6.6e42: overflows f32
      {"u1", 1e300, 0, "f64"},    // overflows f32 (and NIfTI-1's float slope)
      {"i2", 1e-300, 0, "f64"},   // below f32's normal range
      {"i4", 1e-7, -3, "f64"},    // f32's step at 217 (1.5e-5) merges steps of 1e-7
      {"i2", -2.5, 1e20, "f64"},  // f32's step at 1e20 (8.8e12) merges steps of 2.5
      {"i4", 1, 0.5, "f64"},      // full i32 range: f32's step at 2^31 is 256
  };
  for (const Case& c : cases) {
    TempDir d;
    const std::string what =
        std::string(c.dtype) + " slope " + std::to_string(c.slope) + " inter " + std::to_string(c.inter);
    char slope[32], inter[32];
    std::snprintf(slope, sizeof slope, "%.17g", c.slope);
    std::snprintf(inter, sizeof inter, "%.17g", c.inter);
    auto p = test::run_python("numerics_reference.py", {"nifti-scaled", d.file("s.nii"), c.dtype, slope, inter});
    ASSERT_EQ(p.exit_code, 0) << what << p.out << p.err;
    auto r = test::run_sokudo({"volume", d.file("s.nii"), "-o", d.file("s.sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << what << r.err;
    const auto o = info0(d.file("s.sok"));
    EXPECT_EQ(o["source_dtype"], c.source) << what;
    EXPECT_EQ(o["nonfinite"].get<uint64_t>(), 0u) << what;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("s.sok"), "-o", d.file("o.nii")}).exit_code, 0) << what;
    ASSERT_EQ(test::run_sokudo({"extract", d.file("s.sok"), "-o", d.file("o.raw")}).exit_code, 0) << what;
    const double bound = o["error_bound"];
    p = test::run_python("numerics_reference.py",
                         {"nifti-scaled-check", d.file("s.nii"), d.file("o.nii"), d.file("o.raw"),
                          o["source_dtype"] == "f64" ? "f8" : "f4", std::to_string(bound)});
    EXPECT_EQ(p.exit_code, 0) << what << ": " << p.out << p.err;
  }
}
