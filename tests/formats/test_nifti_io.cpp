// NIfTI input and output through the built CLI: nibabel writes the inputs and judges the
// outputs (tests/scripts/nifti_reference.py); handcrafted hostile headers must fail cleanly.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstring>
#include <ostream>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

struct NiftiCase {
  const char* name;
  int version;
  const char* dtype;  // numpy dtype string
  const char* shape;  // X,Y,Z[,T]
  bool gz;
  bool scaled;
};
// Printed without quotes: ctest drops the environment of tests whose generated names contain quotes.
void PrintTo(const NiftiCase& c, std::ostream* os) { *os << c.name; }

struct DataFile {
  const char* path;
};
void PrintTo(const DataFile& f, std::ostream* os) { *os << f.path; }

std::string source_dtype_of(const std::string& archive) {
  auto r = test::run_sokudo({"info", archive, "--json"});
  if (r.exit_code != 0) return "";
  return nlohmann::json::parse(r.out)["objects"][0]["source_dtype"].get<std::string>();
}

// numpy spelling of a sokudo dtype name (little-endian, as extract writes host order).
std::string numpy_dtype(const std::string& d) {
  const char kind = d[0] == 'u' ? 'u' : d[0] == 'i' ? 'i' : 'f';
  return std::string("<") + kind + std::to_string(std::stoi(d.substr(1)) / 8);
}

// volume IN -> a.sok; extract to .nii/.nii.gz and .raw; nibabel compares both with IN.
void round_trip_and_check(const TempDir& d, const std::string& in, bool gz_out) {
  const std::string sok = d.file("a.sok"), out = d.file(gz_out ? "out.nii.gz" : "out.nii"), raw = d.file("out.raw");
  auto r = test::run_sokudo({"volume", in, "-o", sok, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"extract", sok, "-o", out});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_sokudo({"extract", sok, "-o", raw});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string src = source_dtype_of(sok);
  ASSERT_FALSE(src.empty());
  r = test::run_python("nifti_reference.py", {"check", in, out, raw, numpy_dtype(src)});
  EXPECT_EQ(r.exit_code, 0) << r.err << r.out;
}

}  // namespace

class NiftiRoundTrip : public ::testing::TestWithParam<NiftiCase> {};

TEST_P(NiftiRoundTrip, NibabelSeesTheSameValues) {
  const NiftiCase& c = GetParam();
  TempDir d;
  const std::string in = d.file(c.gz ? "in.nii.gz" : "in.nii");
  std::vector<std::string> args = {"write",   in,      "--dtype",   c.dtype,
                                   "--shape", c.shape, "--version", std::to_string(c.version)};
  if (c.scaled) args.push_back("--scaled");
  auto r = test::run_python("nifti_reference.py", args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  round_trip_and_check(d, in, c.gz);
}

INSTANTIATE_TEST_SUITE_P(Nibabel, NiftiRoundTrip,
                         ::testing::Values(
                             // every dtype, NIfTI-1 .nii, odd dims
                             NiftiCase{"n1_u8", 1, "u1", "257,129,33", false, false},
                             NiftiCase{"n1_i8", 1, "i1", "257,129,33", false, false},
                             NiftiCase{"n1_u16", 1, "u2", "257,129,33", false, false},
                             NiftiCase{"n1_i16", 1, "i2", "257,129,33", false, false},
                             NiftiCase{"n1_u32", 1, "u4", "257,129,33", false, false},
                             NiftiCase{"n1_i32", 1, "i4", "257,129,33", false, false},
                             NiftiCase{"n1_u64", 1, "u8", "257,129,33", false, false},
                             NiftiCase{"n1_i64", 1, "i8", "257,129,33", false, false},
                             NiftiCase{"n1_f32", 1, "f4", "257,129,33", false, false},
                             NiftiCase{"n1_f64", 1, "f8", "257,129,33", false, false},
                             // NIfTI-2, gzip, other shapes
                             NiftiCase{"n2_i16", 2, "i2", "257,129,33", false, false},
                             NiftiCase{"n2_f32_gz", 2, "f4", "257,129,33", true, false},
                             NiftiCase{"n2_u64_gz", 2, "u8", "65,33,33", true, false},
                             NiftiCase{"n1_u8_gz", 1, "u1", "257,129,33", true, false},
                             NiftiCase{"n1_i32_gz", 1, "i4", "65,33,33", true, false},
                             NiftiCase{"n2_f64", 2, "f8", "65,33,33", false, false},
                             NiftiCase{"n1_u8_1x1x1", 1, "u1", "1,1,1", false, false},
                             NiftiCase{"n2_f32_1x1x1_gz", 2, "f4", "1,1,1", true, false},
                             NiftiCase{"n1_i8_65x33x33", 1, "i1", "65,33,33", false, false},
                             NiftiCase{"n2_u16_65x33x33", 2, "u2", "65,33,33", false, false},
                             // big-endian files
                             NiftiCase{"n1_be_i16", 1, ">i2", "257,129,33", false, false},
                             NiftiCase{"n2_be_f4_gz", 2, ">f4", "65,33,33", true, false},
                             NiftiCase{"n1_be_u4", 1, ">u4", "65,33,33", false, false},
                             NiftiCase{"n1_be_f8_4d", 1, ">f8", "33,17,9,3", false, false},
                             // 4D
                             NiftiCase{"n1_i16_4d_gz", 1, "i2", "65,33,33,3", true, false},
                             NiftiCase{"n2_f32_4d", 2, "f4", "33,17,9,4", false, false},
                             // scl_slope / scl_inter chosen by nibabel
                             NiftiCase{"n1_i16_scaled", 1, "i2", "257,129,33", false, true},
                             NiftiCase{"n2_u8_scaled_gz", 2, "u1", "65,33,33", true, true},
                             NiftiCase{"n1_i16_scaled_4d", 1, "i2", "33,17,9,3", false, true},
                             NiftiCase{"n1_be_i16_scaled", 1, ">i2", "65,33,33", false, true}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(NiftiPair, HeaderImagePairsRoundTrip) {
  for (const char* version : {"1", "2"}) {
    TempDir d;
    auto r = test::run_python("nifti_reference.py", {"write", d.file("in.hdr"), "--dtype", ">i2", "--shape",
                                                     "65,33,9,2", "--version", version});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_TRUE(test::file_exists(d.file("in.img")));
    round_trip_and_check(d, d.file("in.hdr"), false);
  }
}

// Real files written by other software (tests/data).
class NiftiRealFile : public ::testing::TestWithParam<DataFile> {};

TEST_P(NiftiRealFile, RoundTripsExactlyAgainstNibabel) {
  const std::string in = test::test_data(GetParam().path);
  if (in.empty()) FAIL() << "tests/data/" << GetParam().path << " is missing";
  TempDir d;
  round_trip_and_check(d, in, false);
}

INSTANTIATE_TEST_SUITE_P(TestData, NiftiRealFile,
                         ::testing::Values(DataFile{"volumes/ch2better.nii.gz"},
                                           DataFile{"volumes/nibabel_anatomical_bigendian.nii"},
                                           DataFile{"volumes/itk_KmeansTest_T1.nii.gz"},
                                           DataFile{"volumes4d/example4d.nii.gz"},
                                           DataFile{"volumes4d/nibabel_functional_sclslope.nii"}),
                         [](const auto& p) {
                           std::string s = p.param.path;
                           s = s.substr(s.find('/') + 1);
                           s = s.substr(0, s.find('.'));
                           return s;
                         });

TEST(NiftiInfo, ReportsGeometryUnitsAndScaling) {
  const std::string in = test::test_data("volumes4d/nibabel_functional_sclslope.nii");
  if (in.empty()) FAIL() << "tests/data/volumes4d is missing";
  TempDir d;
  ASSERT_EQ(test::run_sokudo({"volume", in, "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  auto r = test::run_sokudo({"info", d.file("a.sok"), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto o = nlohmann::json::parse(r.out)["objects"][0];
  EXPECT_EQ(o["dims"], nlohmann::json::array({17, 21, 3}));
  EXPECT_EQ(o["timesteps"], 20);
  EXPECT_EQ(o["source_dtype"], "f32");
  EXPECT_EQ(o["stored_dtype"], "i16");
  EXPECT_NEAR(o["scale"].get<double>(), 0.0754, 1e-4);
  EXPECT_NEAR(o["offset"].get<double>(), 3100.76, 1e-2);
}

TEST(NiftiWriter, WritesSpacingOriginAndUnitsNibabelReads) {
  TempDir d;
  // 1.5 x 0.75 x 2 mm, voxel (0,0,0) centre at (-10, 20, 5.5) in an axis-aligned affine.
  ASSERT_EQ(test::run_python("nifti_reference.py", {"write", d.file("in.nii"), "--dtype", "i2", "--shape", "9,8,7"})
                .exit_code,
            0);
  ASSERT_EQ(test::run_sokudo({"volume", d.file("in.nii"), "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.nii.gz")}).exit_code, 0);
  auto r = test::run_command(
      test::shell_quote(test::env_or("SOKUDO_PYTHON", "/usr/bin/python3")) +
      " -c 'import nibabel as n,sys; i=n.load(sys.argv[1]); print(list(i.affine[:3,3]), list(i.header.get_zooms()), "
      "i.header.get_xyzt_units()[0])' " +
      test::shell_quote(d.file("out.nii.gz")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "[-10.0, 20.0, 5.5] [1.5, 0.75, 2.0] mm\n");
}

TEST(NiftiWriter, FailedExtractPublishesNothing) {
  TempDir d;
  ASSERT_EQ(test::run_python("nifti_reference.py", {"write", d.file("in.nii"), "--dtype", "u1", "--shape", "9,8,7"})
                .exit_code,
            0);
  ASSERT_EQ(test::run_sokudo({"volume", d.file("in.nii"), "-o", d.file("a.sok"), "-q"}).exit_code, 0);
  auto r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("missing_dir/out.nii")});
  EXPECT_EQ(r.exit_code, 4) << r.err;  // the output could not be written
  EXPECT_NE(r.err.find("out.nii"), std::string::npos) << r.err;
  EXPECT_EQ(test::list_dir(d.path()).size(), 2u);
}

// ---- hostile headers: handcrafted bytes --------------------------------------------------

namespace {

template <typename T>
void put(std::vector<unsigned char>& b, size_t at, T v) {
  std::memcpy(&b[at], &v, sizeof v);
}

// A valid little-endian NIfTI-1 single file: u8 (or `datatype`) x*y*z, data after offset 352.
std::vector<unsigned char> nifti1_file(int16_t x, int16_t y, int16_t z, int16_t datatype = 2, int16_t bitpix = 8) {
  std::vector<unsigned char> b(352, 0);
  put<int32_t>(b, 0, 348);
  const int16_t dim[8] = {3, x, y, z, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<int16_t>(b, 40 + 2 * i, dim[i]);
  put<int16_t>(b, 70, datatype);
  put<int16_t>(b, 72, bitpix);
  for (int i = 0; i < 8; ++i) put<float>(b, 76 + 4 * i, 1.0f);
  put<float>(b, 108, 352.0f);
  put<float>(b, 112, 1.0f);  // scl_slope
  std::memcpy(&b[344], "n+1", 4);
  if (x > 0 && y > 0 && z > 0) b.resize(352 + size_t(x) * size_t(y) * size_t(z) * size_t(bitpix / 8), 7);
  return b;
}

std::vector<unsigned char> nifti2_file(int64_t x, int64_t y, int64_t z) {
  std::vector<unsigned char> b(544, 0);
  put<int32_t>(b, 0, 540);
  std::memcpy(&b[4], "n+2\0\r\n\032\n", 8);
  put<int16_t>(b, 12, 2);
  put<int16_t>(b, 14, 8);
  const int64_t dim[8] = {3, x, y, z, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<int64_t>(b, 16 + 8 * i, dim[i]);
  for (int i = 0; i < 8; ++i) put<double>(b, 104 + 8 * i, 1.0);
  put<int64_t>(b, 168, 544);
  put<double>(b, 176, 1.0);
  b.resize(b.size() + 64, 1);
  return b;
}

void expect_rejected(const std::vector<unsigned char>& bytes, const std::string& cause, const char* name = "bad.nii",
                     bool gzip = false) {
  TempDir d;
  const std::string in = d.file(name);
  if (gzip) {
    test::write_file(d.file("plain"), bytes.data(), bytes.size());
    ASSERT_EQ(test::run_command("gzip -c " + test::shell_quote(d.file("plain")) + " > " + test::shell_quote(in) +
                                " && rm " + test::shell_quote(d.file("plain")))
                  .exit_code,
              0);
  } else {
    test::write_file(in, bytes.data(), bytes.size());
  }
  auto r = test::run_sokudo({"volume", in, "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find(in), std::string::npos) << "message does not name the file: " << r.err;
  EXPECT_NE(r.err.find(cause), std::string::npos) << "expected '" << cause << "' in: " << r.err;
  EXPECT_EQ(test::list_dir(d.path()), std::vector<std::string>{name}) << "something was written at -o";
}

}  // namespace

TEST(NiftiHostile, HandcraftedValidFileConverts) {
  TempDir d;
  const auto b = nifti1_file(5, 4, 3);
  test::write_file(d.file("ok.nii"), b.data(), b.size());
  auto r = test::run_sokudo({"volume", d.file("ok.nii"), "-o", d.file("a.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const auto b2 = nifti2_file(4, 4, 4);
  test::write_file(d.file("ok2.nii"), b2.data(), b2.size());
  r = test::run_sokudo({"volume", d.file("ok2.nii"), "-o", d.file("b.sok"), "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(NiftiHostile, RejectsZeroExtent) { expect_rejected(nifti1_file(0, 4, 4), "dim[1] = 0"); }
TEST(NiftiHostile, RejectsNegativeExtent) { expect_rejected(nifti1_file(8, -3, 4), "dim[2] = -3"); }

TEST(NiftiHostile, RejectsBadDimensionCount) {
  auto b = nifti1_file(4, 4, 4);
  put<int16_t>(b, 40, 9);
  expect_rejected(b, "dim[0] = 9");
}

TEST(NiftiHostile, RejectsDimsThatOverflow) {
  expect_rejected(nifti2_file(int64_t(1) << 40, int64_t(1) << 40, int64_t(1) << 20), "overflow");
}

TEST(NiftiHostile, RejectsDimsFarBeyondTheFile) {
  auto b = nifti1_file(2, 2, 2, 64, 64);
  for (int i = 1; i <= 3; ++i) put<int16_t>(b, 40 + 2 * i, int16_t(32767));
  expect_rejected(b, "truncated");
}

TEST(NiftiHostile, RejectsVoxOffsetPastTheEnd) {
  auto b = nifti1_file(4, 4, 4);
  put<float>(b, 108, 1.0e6f);
  expect_rejected(b, "beyond the end");
}

TEST(NiftiHostile, RejectsVoxOffsetInsideTheHeader) {
  auto b = nifti1_file(4, 4, 4);
  put<float>(b, 108, 100.0f);
  expect_rejected(b, "inside the 348-byte header");
}

TEST(NiftiHostile, RejectsTruncatedData) {
  auto b = nifti1_file(16, 16, 16);
  b.resize(b.size() - 100);
  expect_rejected(b, "truncated");
}

TEST(NiftiHostile, RejectsTruncatedGzipData) {
  auto b = nifti1_file(40, 40, 40);
  b.resize(b.size() - 1000);
  expect_rejected(b, "truncated", "bad.nii.gz", true);
}

TEST(NiftiHostile, RejectsTruncatedHeader) {
  auto b = nifti1_file(4, 4, 4);
  b.resize(200);
  expect_rejected(b, "inside the 348-byte NIfTI-1 header");
}

TEST(NiftiHostile, RejectsComplexData) { expect_rejected(nifti1_file(4, 4, 4, 32, 64), "complex64"); }
TEST(NiftiHostile, RejectsRgbData) { expect_rejected(nifti1_file(4, 4, 4, 128, 24), "RGB24"); }

TEST(NiftiHostile, RejectsFiveDimensions) {
  auto b = nifti1_file(4, 4, 4);
  put<int16_t>(b, 40, 5);
  put<int16_t>(b, 50, 2);
  expect_rejected(b, "dim[5] = 2");
}
