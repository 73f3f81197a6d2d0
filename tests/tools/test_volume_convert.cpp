// sokudo volume / extract / verify / info through the built binary, on generated raw inputs.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <random>

#include "formats/archive/archive_reader.h"
#include "formats/archive/dtype.h"
#include "formats/archive/volume_view.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

std::vector<unsigned char> random_volume(DType t, uint64_t n, uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<unsigned char> v(n * dtype_size(t));
  for (uint64_t i = 0; i < n; ++i) {
    double x;
    if (dtype_is_float(t))
      x = std::normal_distribution<double>(0, 1000)(rng);
    else
      x = std::uniform_real_distribution<double>(dtype_lowest(t), dtype_highest(t))(rng);
    store_from_double(t, v.data(), i, x);
  }
  // A constant region so some bricks classify as constant.
  for (uint64_t i = 0; i < std::min<uint64_t>(n, 70000); ++i) std::memcpy(&v[i * dtype_size(t)], &v[0], dtype_size(t));
  return v;
}

std::string dims_arg(uint64_t x, uint64_t y, uint64_t z) {
  return std::to_string(x) + "," + std::to_string(y) + "," + std::to_string(z);
}

}  // namespace

class RawRoundTrip : public ::testing::TestWithParam<std::tuple<DType, std::array<uint64_t, 3>>> {};

TEST_P(RawRoundTrip, NativeStoreExtractsIdenticalBytes) {
  const auto [t, dims] = GetParam();
  TempDir d;
  const uint64_t n = dims[0] * dims[1] * dims[2];
  const auto data = random_volume(t, n, 42);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", dims_arg(dims[0], dims[1], dims[2]), "--dtype",
                             dtype_name(t), "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"verify", d.file("a.sok")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::read_file(d.file("out.raw")), data);
}

INSTANTIATE_TEST_SUITE_P(
    DtypesAndOddDims, RawRoundTrip,
    ::testing::Combine(::testing::Values(DType::kU8, DType::kI8, DType::kU16, DType::kI16, DType::kU32, DType::kI32,
                                         DType::kU64, DType::kI64, DType::kF32, DType::kF64),
                       ::testing::Values(std::array<uint64_t, 3>{257, 129, 33}, std::array<uint64_t, 3>{1, 1, 1},
                                         std::array<uint64_t, 3>{65, 33, 33})),
    [](const auto& param_info) {
      const auto& d = std::get<1>(param_info.param);
      return std::string(dtype_name(std::get<0>(param_info.param))) + "_" + std::to_string(d[0]) + "x" +
             std::to_string(d[1]) + "x" + std::to_string(d[2]);
    });

TEST(VolumeConvert, BigEndianRawWithOffsetRoundTrips) {
  TempDir d;
  const uint64_t n = 70 * 40 * 35;
  auto data = random_volume(DType::kI16, n, 7);
  std::vector<unsigned char> file(100, 0xab);
  auto be = data;
  byteswap_inplace(be.data(), n, 2);
  file.insert(file.end(), be.begin(), be.end());
  test::write_file(d.file("in.raw"), file.data(), file.size());
  auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", "70,40,35", "--dtype", "i16", "--endian", "big",
                             "--offset", "100", "-o", d.file("a.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("out.raw")), data);
}

TEST(VolumeConvert, ThreadCountDoesNotChangeTheArchive) {
  TempDir d;
  const auto data = random_volume(DType::kU16, 300 * 200 * 90, 3);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  for (const char* th : {"1", "2"}) {
    auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", "300,200,90", "--dtype", "u16", "--threads", th,
                               "--store", "u8", "--window", "0:40000", "--empty-below", "1000", "-o",
                               d.file(std::string("t") + th + ".sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  EXPECT_EQ(test::read_file(d.file("t1.sok")), test::read_file(d.file("t2.sok")));
}

TEST(VolumeConvert, InfoJsonHasTheDocumentedFields) {
  TempDir d;
  const auto data = random_volume(DType::kU8, 100 * 50 * 40, 5);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  ASSERT_EQ(test::run_sokudo(
                {"volume", d.file("in.raw"), "--dims", "100,50,40", "--dtype", "u8", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  auto r = test::run_sokudo({"info", d.file("a.sok"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["format_version"], "1.3");
  const auto& o = j["objects"][0];
  EXPECT_EQ(o["kind"], "volume");
  EXPECT_EQ(o["dims"], nlohmann::json::array({100, 50, 40}));
  EXPECT_EQ(o["brick"], nlohmann::json::array({64, 32, 32}));
  EXPECT_EQ(o["timesteps"], 1);
  EXPECT_EQ(o["levels"], 2);
  EXPECT_EQ(o["source_dtype"], "u8");
  EXPECT_EQ(o["stored_dtype"], "u8");
  EXPECT_EQ(o["bricks"]["total"], 2 * 2 * 2);
  for (const char* k : {"name", "spacing", "scale", "offset", "error_bound", "bytes_stored"})
    EXPECT_TRUE(o.contains(k)) << k;
  const auto& b = o["bricks"];
  EXPECT_EQ(b["empty"].get<int>() + b["constant"].get<int>() + b["stored"].get<int>(), b["total"].get<int>());
}

TEST(VolumeConvert, MissingInputIsAClearErrorAndNothingIsWritten) {
  TempDir d;
  auto r = test::run_sokudo({"volume", d.file("nope.raw"), "--dims", "4,4,4", "--dtype", "u8", "-o", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nope.raw"), std::string::npos) << r.err;
  EXPECT_TRUE(test::list_dir(d.path()).empty());
}

TEST(VolumeConvert, RawSmallerThanDimsSayIsRejected) {
  TempDir d;
  test::write_file(d.file("in.raw"), "abcd", 4);
  auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", "4,4,4", "--dtype", "u8", "-o", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("need"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{"in.raw"});
}

TEST(VolumeConvert, FourDimensionalRawKeepsEveryTimeStep) {
  TempDir d;
  const uint64_t X = 70, Y = 33, Z = 40, T = 3, n = X * Y * Z;
  const auto data = random_volume(DType::kI16, n * T, 21);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  ASSERT_EQ(test::run_sokudo(
                {"volume", d.file("in.raw"), "--dims", "70,33,40,3", "--dtype", "i16", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  auto j = nlohmann::json::parse(test::run_sokudo({"info", d.file("a.sok"), "--json"}).out)["objects"][0];
  EXPECT_EQ(j["timesteps"], 3);
  EXPECT_EQ(j["bricks"]["total"], 2 * 2 * 2 * 3);  // level 0 summed over time steps
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("all.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("all.raw")), data);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "--time", "2", "-o", d.file("t2.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("t2.raw")), std::vector<unsigned char>(data.begin() + 2 * n * 2, data.end()));
  EXPECT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "--time", "3", "-o", d.file("bad.raw")}).exit_code, 1);
}

TEST(VolumeConvert, RegionExtractMatchesTheCrop) {
  TempDir d;
  const uint64_t X = 150, Y = 90, Z = 70;
  const auto data = random_volume(DType::kU16, X * Y * Z, 22);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  ASSERT_EQ(test::run_sokudo(
                {"volume", d.file("in.raw"), "--dims", "150,90,70", "--dtype", "u16", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  ASSERT_EQ(
      test::run_sokudo({"extract", d.file("a.sok"), "--region", "60,10,30,131,77,69", "-o", d.file("c.raw")}).exit_code,
      0);
  const auto crop = test::read_file(d.file("c.raw"));
  ASSERT_EQ(crop.size(), size_t(71 * 67 * 39 * 2));
  size_t k = 0;
  bool same = true;
  for (uint64_t z = 30; z < 69; ++z)
    for (uint64_t y = 10; y < 77; ++y)
      for (uint64_t x = 60; x < 131; ++x, k += 2)
        same = same && std::memcmp(&crop[k], &data[((z * Y + y) * X + x) * 2], 2) == 0;
  EXPECT_TRUE(same);
  EXPECT_EQ(
      test::run_sokudo({"extract", d.file("a.sok"), "--region", "0,0,0,151,1,1", "-o", d.file("x.raw")}).exit_code, 1);
}

TEST(VolumeConvert, SeveralInputsBecomeSeveralObjects) {
  TempDir d;
  const auto a = random_volume(DType::kU8, 40 * 40 * 40, 1), b = random_volume(DType::kU8, 40 * 40 * 40, 2);
  test::write_file(d.file("first.raw"), a.data(), a.size());
  test::write_file(d.file("second.raw"), b.data(), b.size());
  ASSERT_EQ(test::run_sokudo({"volume", d.file("first.raw"), d.file("second.raw"), "--dims", "40,40,40", "--dtype",
                              "u8", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  auto r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("x.raw")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--object"), std::string::npos) << r.err;
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "--object", "second", "-o", d.file("s.raw")}).exit_code, 0);
  EXPECT_EQ(test::read_file(d.file("s.raw")), b);
}

TEST(VolumeConvert, VerifyListsACorruptedBrickAndExitsThree) {
  TempDir d;
  const auto data = random_volume(DType::kU16, 128 * 64 * 64, 23);
  test::write_file(d.file("in.raw"), data.data(), data.size());
  ASSERT_EQ(test::run_sokudo(
                {"volume", d.file("in.raw"), "--dims", "128,64,64", "--dtype", "u16", "-o", d.file("a.sok"), "-q"})
                .exit_code,
            0);
  uint64_t offset = 0;
  {
    auto a = Archive::open(d.file("a.sok"));
    ASSERT_TRUE(a.is_ok());
    auto v = VolumeView::open(**a, 0);
    ASSERT_TRUE(v.is_ok());
    offset = v->bricks(0, 0)[3].offset;
  }
  auto bytes = test::read_file(d.file("a.sok"));
  bytes[offset + 100] ^= 0x40;
  test::write_file(d.file("a.sok"), bytes.data(), bytes.size());
  auto r = test::run_sokudo({"verify", d.file("a.sok")});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("brick 3: payload checksum mismatch"), std::string::npos) << r.err;
}
