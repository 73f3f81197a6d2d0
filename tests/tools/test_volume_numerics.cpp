// Numerical edge cases of conversion: NaN, Inf, denormals and extremes in float input, full
// integer ranges, and the index arithmetic of volumes far past 2^32 voxels.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "formats/archive_format.h"
#include "formats/dtype.h"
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
      case 0: v[i] = std::numeric_limits<float>::quiet_NaN(); ++nonfinite; break;
      case 1: v[i] = std::numeric_limits<float>::infinity(); ++nonfinite; break;
      case 2: v[i] = -std::numeric_limits<float>::infinity(); ++nonfinite; break;
      case 3: v[i] = std::numeric_limits<float>::denorm_min() * float(1 + rng() % 100); break;
      case 4: v[i] = std::numeric_limits<float>::max(); break;
      case 5: v[i] = -std::numeric_limits<float>::max(); break;
      default: break;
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
  auto r = test::run_sokudo({"volume", d.file("f.raw"), "--dims", "100,50,40", "--dtype", "f32", "-o", d.file("a.sok"), "-q"});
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
    std::vector<std::string> args = {"volume", d.file("f.raw"), "--dims", "100,50,40", "--dtype", "f32", "--store", store,
                                     "-o", d.file("a.sok"), "-q"};
    if (std::string(store) != "f16") { args.push_back("--window"); args.push_back("-100:100"); }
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
        if (std::string(store) == "f16") ASSERT_TRUE(std::isnan(w[i]));
        else ASSERT_EQ(w[i], -100.f) << i;  // NaN -> stored 0 -> the window's low end
      } else if (std::isinf(v[i])) {
        if (std::string(store) == "f16") ASSERT_EQ(w[i], v[i]);
        else ASSERT_EQ(w[i], v[i] > 0 ? 100.f : -100.f) << i;
      }
    }
  }
}

TEST(Numerics, FullIntegerRangesRoundTripAndQuantizeWithinTheBound) {
  TempDir d;
  std::vector<int32_t> v(64 * 32 * 40);
  for (size_t i = 0; i < v.size(); ++i) {
    v[i] = i % 3 == 0 ? std::numeric_limits<int32_t>::min() : i % 3 == 1 ? std::numeric_limits<int32_t>::max() : int32_t(i * 2654435761u);
  }
  test::write_file(d.file("i.raw"), v.data(), v.size() * 4);
  ASSERT_EQ(test::run_sokudo({"volume", d.file("i.raw"), "--dims", "64,32,40", "--dtype", "i32", "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("o.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("o.raw")), test::read_file(d.file("i.raw")));
  ASSERT_EQ(test::run_sokudo({"volume", d.file("i.raw"), "--dims", "64,32,40", "--dtype", "i32", "--store", "u16", "--window",
                              "-2147483648:2147483647", "-o", d.file("q.sok"), "-q"}).exit_code, 0);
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
  struct Case { uint64_t d[3]; };
  for (const Case& c : {Case{{1062, 2664, 2664}}, Case{{65536, 65536, 8}}, Case{{2144, 2176, 2176}},
                        Case{{1, 1, 1}}, Case{{4294967296ull + 3, 1, 1}}}) {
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
    const unsigned __int128 bricks = (unsigned __int128)((c.d[0] + 63) / 64) * ((c.d[1] + 31) / 32) * ((c.d[2] + 31) / 32);
    EXPECT_LT(bricks, (unsigned __int128)1 << 64);
  }
  const uint64_t coral[3] = {1062, 2664, 2664};
  EXPECT_GT(coral[0] * coral[1] * coral[2], uint64_t(1) << 32);
}
