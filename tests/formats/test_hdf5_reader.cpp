// HDF5 volume reader: files written by h5py (tests/scripts/write_hdf5_volume.py) and the real
// MINC2 files in tests/data, through the CLI (volume --store native, then extract, compared
// byte for byte with numpy's array) and through the reader itself (arbitrary slabs).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>

#include "formats/io/volume_reader.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

// sokudo volume IN (--store native) then extract to raw; the extracted bytes must equal `ref`.
::testing::AssertionResult round_trips(const TempDir& d, const std::string& in, const std::vector<unsigned char>& ref,
                                       std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {"volume", in, "-o", d.file("a.sok"), "--store", "native", "-q"};
  args.insert(args.end(), extra.begin(), extra.end());
  auto r = test::run_sokudo(args);
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "volume exit " << r.exit_code << ": " << r.err;
  r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")});
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "extract exit " << r.exit_code << ": " << r.err;
  const auto out = test::read_file(d.file("out.raw"));
  if (out.size() != ref.size())
    return ::testing::AssertionFailure() << "extracted " << out.size() << " bytes, expected " << ref.size();
  if (out != ref) {
    size_t i = 0;
    while (out[i] == ref[i]) ++i;
    return ::testing::AssertionFailure() << "extracted bytes differ from the reference first at byte " << i;
  }
  return ::testing::AssertionSuccess();
}

// Expects `sokudo volume IN ...` to fail with exit code 2 and a message containing every string
// in `says`; nothing may be left at -o.
void expect_input_error(const TempDir& d, const std::string& in, const std::vector<std::string>& says,
                        std::vector<std::string> extra = {}) {
  std::vector<std::string> args = {"volume", in, "-o", d.file("bad.sok"), "-q"};
  args.insert(args.end(), extra.begin(), extra.end());
  auto r = test::run_sokudo(args);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  for (const auto& s : says) EXPECT_NE(r.err.find(s), std::string::npos) << "message lacks '" << s << "': " << r.err;
  EXPECT_FALSE(test::file_exists(d.file("bad.sok")));
}

std::string param_name(std::string s) {
  std::string out;
  for (char c : s) {
    if (c == '>')
      out += "be_";
    else if (std::isalnum(static_cast<unsigned char>(c)))
      out += c;
    else
      out += '_';
  }
  return out;
}

}  // namespace

// --- dtypes x storage layouts -----------------------------------------------------------------

class Hdf5Dtypes : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(Hdf5Dtypes, NativeStoreExtractsTheH5pyArray) {
  const auto& [dtype, layout] = GetParam();
  TempDir d;
  std::vector<std::string> args = {"--shape", "33,33,65", "--dtype", dtype, "--ref", d.file("ref.raw")};
  if (layout != "contiguous") args.insert(args.end(), {"--chunks", "16,32,32", "--gzip", "1"});
  if (layout == "shuffle_gzip") args.push_back("--shuffle");
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), args));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
}

INSTANTIATE_TEST_SUITE_P(DXchange, Hdf5Dtypes,
                         ::testing::Combine(::testing::Values("u1", "u2", "i2", "u4", "i4", "f4", "f8", "u8", "i1",
                                                              "i8", ">u2", ">i4", ">f8", "bool"),
                                            ::testing::Values("contiguous", "gzip")),
                         [](const auto& p) { return param_name(std::get<0>(p.param)) + "_" + std::get<1>(p.param); });

class Hdf5Dims : public ::testing::TestWithParam<std::tuple<std::array<uint64_t, 3>, std::string>> {};

TEST_P(Hdf5Dims, OddDimsRoundTrip) {
  const auto& [dims, layout] = GetParam();  // dims as x, y, z
  TempDir d;
  const std::string shape = std::to_string(dims[2]) + "," + std::to_string(dims[1]) + "," + std::to_string(dims[0]);
  std::vector<std::string> args = {"--shape", shape, "--dtype", "u2", "--ref", d.file("ref.raw")};
  if (layout != "contiguous") {
    // h5py refuses chunks larger than a fixed-size dataset.
    const std::string chunks = std::to_string(std::min<uint64_t>(16, dims[2])) + "," +
                               std::to_string(std::min<uint64_t>(32, dims[1])) + "," +
                               std::to_string(std::min<uint64_t>(32, dims[0]));
    args.insert(args.end(), {"--chunks", chunks, "--gzip", "1"});
    if (layout == "shuffle_gzip") args.push_back("--shuffle");
  }
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), args));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
}

INSTANTIATE_TEST_SUITE_P(DXchange, Hdf5Dims,
                         ::testing::Combine(::testing::Values(std::array<uint64_t, 3>{257, 129, 33},
                                                              std::array<uint64_t, 3>{1, 1, 1},
                                                              std::array<uint64_t, 3>{65, 33, 33}),
                                            ::testing::Values("contiguous", "gzip", "shuffle_gzip")),
                         [](const auto& p) {
                           const auto& d = std::get<0>(p.param);
                           return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]) + "_" +
                                  std::get<1>(p.param);
                         });

// --- layouts and dataset choice ----------------------------------------------------------------

TEST(Hdf5Reader, SzipCompressedDatasetRoundTrips) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "33,129,257", "--dtype", "u2", "--chunks", "16,32,64",
                                                 "--szip", "--ref", d.file("ref.raw")}));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
}

TEST(Hdf5Reader, FourDimensionalDatasetRoundTripsEveryTimeStep) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "3,20,30,40", "--dtype", "i2", "--chunks", "1,8,16,16",
                                                 "--gzip", "4", "--ref", d.file("ref.raw")}));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
  auto r = test::run_sokudo({"info", d.file("a.sok")});
  EXPECT_NE(r.out.find("timesteps: 3"), std::string::npos) << r.out;
}

TEST(Hdf5Reader, DatasetOptionChoosesAmongSeveral) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(
      d.file("in.h5"), {"--dataset", "/scan/recon", "--shape", "20,30,40", "--dtype", "f4", "--ref", d.file("ref.raw"),
                        "--extra", "/scan/other:20,30,40:u2", "--extra", "/scan/dark:30,40:u2"}));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw")), {"--dataset", "/scan/recon"}));
  // Without --dataset the choice is ambiguous: the message lists both candidates.
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "/scan/recon", "/scan/other", "--dataset"});
}

TEST(Hdf5Reader, DefaultPicksTheOnlyVolumeDataset) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(
      d.file("in.h5"), {"--dataset", "/entry/instrument/volume", "--shape", "10,20,30", "--dtype", "u2", "--ref",
                        d.file("ref.raw"), "--extra", "/entry/dark:20,30:u2", "--extra", "/entry/theta:100:f4"}));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
}

TEST(Hdf5Reader, ExchangeDataWinsOverOtherVolumes) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "10,20,30", "--dtype", "u1", "--ref", d.file("ref.raw"),
                                                 "--extra", "/exchange/data_white:10,20,30:u2"}));
  EXPECT_TRUE(round_trips(d, d.file("in.h5"), test::read_file(d.file("ref.raw"))));
}

TEST(Hdf5Reader, RejectsAMissingDataset) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "4,5,6", "--dtype", "u1"}));
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "/no/such", "/exchange/data"}, {"--dataset", "/no/such"});
}

TEST(Hdf5Reader, RejectsAFileWithOnlyTwoDimensionalData) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--no-main", "--extra", "/image:20,30:u2"}));
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "no 3D or 4D", "/image"});
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "/image", "2D"}, {"--dataset", "/image"});
}

TEST(Hdf5Reader, RejectsCompoundAndStringTypes) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--no-main", "--compound", "/exchange/data", "--string", "/labels"}));
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "/exchange/data", "compound"});
  expect_input_error(d, d.file("in.h5"), {d.file("in.h5"), "/labels", "string"}, {"--dataset", "/labels"});
}

TEST(Hdf5Reader, RejectsZeroAndOverflowingDims) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("zero.h5"), {"--shape", "0,10,10", "--dtype", "u2", "--unwritten"}));
  expect_input_error(d, d.file("zero.h5"), {d.file("zero.h5"), "/exchange/data", "0"});
  // 2^21 cubed doubles: 2^66 bytes. Chunked, so HDF5 allocates nothing.
  ASSERT_TRUE(test::write_hdf5(d.file("huge.h5"), {"--shape", "2097152,2097152,2097152", "--dtype", "f8", "--chunks",
                                                   "1,256,256", "--unwritten"}));
  expect_input_error(d, d.file("huge.h5"), {d.file("huge.h5"), "overflow"});
}

TEST(Hdf5Reader, RejectsFilesThatAreNotHdf5) {
  TempDir d;
  const std::string junk = "this is not an HDF5 file at all, just text";
  test::write_file(d.file("junk.h5"), junk.data(), junk.size());
  expect_input_error(d, d.file("junk.h5"), {d.file("junk.h5"), "HDF5"});
  expect_input_error(d, d.file("missing.h5"), {d.file("missing.h5")});
}

// --- real MINC2 files (HDF5 written by MINC tools, shipped with nibabel) ------------------------

class Minc2Files : public ::testing::TestWithParam<std::string> {};

TEST_P(Minc2Files, ImageMatchesH5py) {
  const std::string in = test::test_data("hdf5/" + GetParam());
  if (in.empty()) FAIL() << "tests/data is missing";
  TempDir d;
  auto r = test::run_python("dump_hdf5_dataset.py", {in, "/minc-2.0/image/0/image", d.file("ref.raw")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(round_trips(d, in, test::read_file(d.file("ref.raw"))));
}

INSTANTIATE_TEST_SUITE_P(TestData, Minc2Files, ::testing::Values("small.mnc", "minc2_4d.mnc"),
                         [](const auto& p) { return param_name(p.param); });

// --- the reader itself ---------------------------------------------------------------------------

TEST(Hdf5Reader, ReadsArbitrarySlabsOfAChunkedDataset) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "70,33,65", "--dtype", "u2", "--chunks", "16,32,32",
                                                 "--gzip", "1", "--ref", d.file("ref.raw")}));
  const auto ref = test::read_file(d.file("ref.raw"));
  auto r = open_volume({d.file("in.h5")}, ReaderOptions{});
  ASSERT_TRUE(r) << r.status().to_string();
  VolumeReader& v = **r;
  EXPECT_STREQ(v.format_name(), "hdf5");
  EXPECT_EQ(v.info().dims, (std::array<uint64_t, 3>{65, 33, 70}));
  EXPECT_EQ(v.info().dtype, DType::kU16);
  EXPECT_EQ(v.preferred_slab_depth(), 16u);
  EXPECT_NE(v.info().description.find("/exchange/data"), std::string::npos) << v.info().description;
  EXPECT_NE(v.info().description.find("chunks 32x32x16"), std::string::npos) << v.info().description;
  EXPECT_NE(v.info().description.find("gzip 1"), std::string::npos) << v.info().description;
  v.set_slab_depth(32);
  const uint64_t slice = 65 * 33 * 2;
  uint64_t delivered = 0;
  for (auto [z0, nz] :
       std::vector<std::pair<uint64_t, uint64_t>>{{0, 32}, {32, 32}, {64, 6}, {3, 17}, {17, 33}, {69, 1}, {0, 70}}) {
    std::vector<unsigned char> buf(nz * slice, 0xcd);
    ASSERT_TRUE(v.read_slab(0, z0, nz, buf.data())) << z0;
    EXPECT_TRUE(std::equal(buf.begin(), buf.end(), ref.begin() + long(z0 * slice))) << "z " << z0 << " +" << nz;
    delivered += nz * slice;
  }
  EXPECT_EQ(v.bytes_read(), delivered);
}

TEST(Hdf5Reader, ReadsSlabsOfEachTimeStep) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "2,9,10,11", "--dtype", ">f4", "--chunks", "1,4,10,11",
                                                 "--ref", d.file("ref.raw")}));
  const auto ref = test::read_file(d.file("ref.raw"));
  auto r = open_volume({d.file("in.h5")}, ReaderOptions{});
  ASSERT_TRUE(r) << r.status().to_string();
  VolumeReader& v = **r;
  EXPECT_EQ(v.info().timesteps, 2u);
  EXPECT_EQ(v.info().dtype, DType::kF32);
  EXPECT_EQ(v.preferred_slab_depth(), 4u);
  v.set_slab_depth(32);
  const uint64_t slice = 11 * 10 * 4;
  std::vector<unsigned char> buf(5 * slice);
  ASSERT_TRUE(v.read_slab(1, 2, 5, buf.data()));
  EXPECT_TRUE(std::equal(buf.begin(), buf.end(), ref.begin() + long((9 + 2) * slice)));
}

TEST(Hdf5Reader, ContiguousDatasetPrefersSingleSlices) {
  TempDir d;
  ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), {"--shape", "5,6,7", "--dtype", "i4"}));
  auto r = open_volume({d.file("in.h5")}, ReaderOptions{});
  ASSERT_TRUE(r) << r.status().to_string();
  EXPECT_EQ((*r)->preferred_slab_depth(), 1u);
  EXPECT_NE((*r)->info().description.find("contiguous"), std::string::npos);
}
