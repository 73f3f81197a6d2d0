// What a conversion means: classification against known truth, quantization error against the
// recorded bound, and the LOD pyramid against numpy.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <random>
#include <set>

#include "formats/archive/dtype.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

struct Box {
  uint64_t x0, y0, z0, x1, y1, z1;
};  // half-open voxel box

// Noise uniform in [90, 110] everywhere, structures at >= 600 inside the boxes.
std::vector<uint16_t> phantom(uint64_t X, uint64_t Y, uint64_t Z, const std::vector<Box>& boxes, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(90, 110), signal(600, 1400);
  std::vector<uint16_t> v(X * Y * Z);
  for (auto& x : v) x = uint16_t(noise(rng));
  for (const auto& b : boxes)
    for (uint64_t z = b.z0; z < b.z1; ++z)
      for (uint64_t y = b.y0; y < b.y1; ++y)
        for (uint64_t x = b.x0; x < b.x1; ++x) v[(z * Y + y) * X + x] = uint16_t(signal(rng));
  return v;
}

uint64_t true_nonempty_bricks(uint64_t X, uint64_t Y, uint64_t Z, const std::vector<Box>& boxes) {
  std::set<uint64_t> hit;
  const uint64_t gx = (X + 63) / 64, gy = (Y + 31) / 32;
  (void)Z;
  for (const auto& b : boxes)
    for (uint64_t bz = b.z0 / 32; bz <= (b.z1 - 1) / 32; ++bz)
      for (uint64_t by = b.y0 / 32; by <= (b.y1 - 1) / 32; ++by)
        for (uint64_t bx = b.x0 / 64; bx <= (b.x1 - 1) / 64; ++bx) hit.insert(bx + gx * (by + gy * bz));
  return hit.size();
}

nlohmann::json info(const std::string& archive) {
  auto r = test::run_sokudo({"info", archive, "--json"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return nlohmann::json::parse(r.out)["objects"][0];
}

const std::vector<Box> kBoxes = {
    {10, 10, 5, 60, 40, 30},       // a block spanning brick borders in y
    {130, 70, 40, 131, 71, 41},    // a single bright voxel: its brick must survive
    {64, 0, 64, 128, 32, 96},      // exactly one brick
    {150, 100, 70, 199, 149, 99},  // reaching the odd volume edge
};

}  // namespace

TEST(Classification, NonEmptyBrickCountEqualsTruthOnPhantom) {
  TempDir d;
  const uint64_t X = 199, Y = 149, Z = 99;
  const auto v = phantom(X, Y, Z, kBoxes, 1);
  test::write_file(d.file("p.raw"), v.data(), v.size() * 2);
  auto r = test::run_sokudo({"volume", d.file("p.raw"), "--dims", "199,149,99", "--dtype", "u16", "--empty-below",
                             "110", "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = info(d.file("a.sok"));
  const uint64_t total = o["bricks"]["total"], empty = o["bricks"]["empty"];
  EXPECT_EQ(total, 4u * 5u * 4u);
  EXPECT_EQ(total - empty, true_nonempty_bricks(X, Y, Z, kBoxes));
}

TEST(Classification, EmptyBandCullsOnlyBricksInsideIt) {
  TempDir d;
  const uint64_t X = 199, Y = 149, Z = 99;
  const auto v = phantom(X, Y, Z, kBoxes, 2);
  test::write_file(d.file("p.raw"), v.data(), v.size() * 2);
  // A band that excludes the lowest noise values: no brick is entirely inside it.
  auto r = test::run_sokudo({"volume", d.file("p.raw"), "--dims", "199,149,99", "--dtype", "u16", "--empty-band",
                             "95:110", "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(info(d.file("a.sok"))["bricks"]["empty"], 0);
  r = test::run_sokudo({"volume", d.file("p.raw"), "--dims", "199,149,99", "--dtype", "u16", "--empty-band", "90:110",
                        "-o", d.file("b.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = info(d.file("b.sok"));
  EXPECT_EQ(o["bricks"]["total"].get<uint64_t>() - o["bricks"]["empty"].get<uint64_t>(),
            true_nonempty_bricks(X, Y, Z, kBoxes));
}

TEST(Classification, EmptyAutoLandsBetweenNoiseAndSignal) {
  TempDir d;
  const auto v = phantom(199, 149, 99, kBoxes, 3);
  test::write_file(d.file("p.raw"), v.data(), v.size() * 2);
  auto r = test::run_sokudo(
      {"volume", d.file("p.raw"), "--dims", "199,149,99", "--dtype", "u16", "--empty", "auto", "-o", d.file("a.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto pos = r.err.find("<= ");
  ASSERT_NE(pos, std::string::npos) << r.err;
  const double th = std::strtod(r.err.c_str() + pos + 3, nullptr);
  EXPECT_GE(th, 110.0);
  EXPECT_LT(th, 600.0);
  const auto o = info(d.file("a.sok"));
  EXPECT_EQ(o["bricks"]["total"].get<uint64_t>() - o["bricks"]["empty"].get<uint64_t>(),
            true_nonempty_bricks(199, 149, 99, kBoxes));
}

TEST(Classification, EmptyBricksReadBackAsTheFillAndOthersExactly) {
  TempDir d;
  const auto v = phantom(199, 149, 99, kBoxes, 4);
  test::write_file(d.file("p.raw"), v.data(), v.size() * 2);
  ASSERT_EQ(test::run_sokudo({"volume", d.file("p.raw"), "--dims", "199,149,99", "--dtype", "u16", "--empty-below",
                              "110", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  const auto o = info(d.file("a.sok"));
  const double fill = o["empty_fill"];
  EXPECT_NEAR(fill, 100.0, 0.6);  // the mean of uniform noise in [90, 110]
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
  const auto out = test::read_file(d.file("out.raw"));
  ASSERT_EQ(out.size(), v.size() * 2);
  const auto* w = reinterpret_cast<const uint16_t*>(out.data());
  for (size_t i = 0; i < v.size(); ++i) {
    if (v[i] >= 600)
      ASSERT_EQ(w[i], v[i]) << i;  // structure voxels are never lost
    else
      ASSERT_TRUE(w[i] == v[i] || w[i] == uint16_t(fill)) << i;
  }
}

class Quantization : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(Quantization, MeasuredErrorIsWithinTheRecordedBound) {
  const auto [store, window] = GetParam();
  TempDir d;
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.f, 1.f);
  std::vector<float> v(130 * 70 * 40);
  for (auto& x : v) x = n(rng);
  test::write_file(d.file("f.raw"), v.data(), v.size() * 4);
  auto r = test::run_sokudo({"volume", d.file("f.raw"), "--dims", "130,70,40", "--dtype", "f32", "--store", store,
                             "--window", window, "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = info(d.file("a.sok"));
  EXPECT_EQ(o["stored_dtype"], store);
  EXPECT_EQ(o["source_dtype"], "f32");
  const double bound = o["error_bound"];
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
  auto p = test::run_python("volume_reference.py", {"maxerr", d.file("f.raw"), "f32", d.file("out.raw"), "f32"});
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const double measured = std::strtod(p.out.c_str(), nullptr);
  EXPECT_LE(measured, bound);
  EXPECT_GE(measured, bound * 0.999);  // the bound is the measured maximum, not a loose estimate
  if (window == "-3:3") {
    const double half_step = 6.0 / (store == "u8" ? 255.0 : 65535.0) / 2;
    // Values beyond +-3 are clamped; the bound reports that honestly.
    EXPECT_GT(bound, half_step);
    EXPECT_GT(o["clamped"].get<uint64_t>(), 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(U8AndU16, Quantization,
                         ::testing::Combine(::testing::Values("u8", "u16"), ::testing::Values("-3:3", "-6:6", "auto")),
                         [](const auto& i) {
                           return std::get<0>(i.param) + "_" + test::param_name(std::get<1>(i.param));
                         });

TEST(Quantization, InsideTheWindowErrorIsAtMostHalfAStep) {
  TempDir d;
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> v(100 * 60 * 50);
  for (auto& x : v) x = u(rng);
  test::write_file(d.file("f.raw"), v.data(), v.size() * 4);
  for (const char* store : {"u8", "u16", "f16"}) {
    std::vector<std::string> args = {"volume",  d.file("f.raw"), "--dims", "100,60,50",     "--dtype", "f32",
                                     "--store", store,           "-o",     d.file("a.sok"), "-q"};
    if (std::string(store) != "f16") {
      args.push_back("--window");
      args.push_back("-1:1");
    }
    ASSERT_EQ(test::run_sokudo(args).exit_code, 0);
    const double bound = info(d.file("a.sok"))["error_bound"];
    const double half = std::string(store) == "u8"    ? 1.0 / 255
                        : std::string(store) == "u16" ? 1.0 / 65535
                                                      : std::ldexp(1.0, -12);
    EXPECT_LE(bound, half * (1 + 1e-6)) << store;
    EXPECT_GT(bound, 0) << store;
  }
}

class Lod : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(Lod, EachLevelIsTheFilterOfItsChildren) {
  const auto [dtype, filter] = GetParam();
  TempDir d;
  const uint64_t X = 301, Y = 77, Z = 67;  // odd dims: partial children at the edges
  std::mt19937 rng(5);
  const DType t = *dtype_from_name(dtype);
  std::vector<unsigned char> v(X * Y * Z * dtype_size(t));
  std::uniform_real_distribution<double> u(0, 250);
  for (uint64_t i = 0; i < X * Y * Z; ++i) store_from_double(t, v.data(), i, u(rng) + (i % 1000 == 0 ? 3 : 0));
  test::write_file(d.file("in.raw"), v.data(), v.size());
  ASSERT_EQ(test::run_sokudo({"volume", d.file("in.raw"), "--dims", "301,77,67", "--dtype", dtype, "--lod-filter",
                              filter, "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  const auto o = info(d.file("a.sok"));
  const int levels = o["levels"];
  ASSERT_EQ(levels, 4);
  std::vector<std::string> args = {"lod", filter, dtype, "301,77,67"};
  for (int l = 0; l < levels; ++l) {
    const std::string f = d.file("l" + std::to_string(l) + ".raw");
    auto r = test::run_sokudo({"extract", d.file("a.sok"), "--level", std::to_string(l), "-o", f});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    args.push_back(f);
  }
  EXPECT_EQ(test::read_file(args[4]), v);
  auto p = test::run_python("volume_reference.py", args);
  EXPECT_EQ(p.exit_code, 0) << p.out << p.err;
  EXPECT_EQ(p.out, "ok\n");
}

INSTANTIATE_TEST_SUITE_P(MeanAndMax, Lod,
                         ::testing::Combine(::testing::Values("u8", "i16", "f32"), ::testing::Values("mean", "max")),
                         [](const auto& i) { return std::get<0>(i.param) + "_" + std::get<1>(i.param); });
