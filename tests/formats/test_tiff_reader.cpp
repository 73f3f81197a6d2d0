// TIFF volume reader: slices written by Pillow (tests/scripts/write_tiff_stack.py; tiles by
// ImageMagick's convert) as a directory, a glob, an explicit list and a multi-page file, through
// the CLI (volume --store native, then extract, compared byte for byte with numpy's array) and
// through the reader itself.
#include <gtest/gtest.h>

#include <algorithm>

#include "formats/io/volume_reader.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

::testing::AssertionResult write_tiff(const std::string& out, std::vector<std::string> args) {
  args.insert(args.begin(), out);
  auto r = test::run_python("write_tiff_stack.py", args);
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "write_tiff_stack.py failed: " << r.err;
  return ::testing::AssertionSuccess();
}

::testing::AssertionResult round_trips(const TempDir& d, const std::vector<std::string>& inputs,
                                       const std::vector<unsigned char>& ref) {
  std::vector<std::string> args = {"volume"};
  args.insert(args.end(), inputs.begin(), inputs.end());
  args.insert(args.end(), {"-o", d.file("a.sok"), "--store", "native", "-q"});
  auto r = test::run_sokudo(args);
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "volume exit " << r.exit_code << ": " << r.err;
  r = test::run_sokudo({"extract", d.file("a.sok"), "-o", d.file("out.raw")});
  if (r.exit_code != 0) return ::testing::AssertionFailure() << "extract exit " << r.exit_code << ": " << r.err;
  const auto out = test::read_file(d.file("out.raw"));
  if (out.size() != ref.size())
    return ::testing::AssertionFailure() << "extracted " << out.size() << " bytes, expected " << ref.size();
  if (out != ref) return ::testing::AssertionFailure() << "extracted bytes differ from the reference";
  return ::testing::AssertionSuccess();
}

void expect_input_error(const TempDir& d, const std::vector<std::string>& inputs,
                        const std::vector<std::string>& says) {
  std::vector<std::string> args = {"volume"};
  args.insert(args.end(), inputs.begin(), inputs.end());
  args.insert(args.end(), {"-o", d.file("bad.sok"), "-q"});
  auto r = test::run_sokudo(args);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  for (const auto& s : says) EXPECT_NE(r.err.find(s), std::string::npos) << "message lacks '" << s << "': " << r.err;
  EXPECT_FALSE(test::file_exists(d.file("bad.sok")));
}

}  // namespace

TEST(TiffReader, DirectoryStackReadsInNaturalOrder) {
  TempDir d;
  // slice_0 .. slice_11, unpadded: plain name order would put slice_10 before slice_2.
  ASSERT_TRUE(write_tiff(d.file("stack"), {"--shape", "12,40,50", "--dtype", "u2", "--ref", d.file("ref.raw")}));
  EXPECT_TRUE(round_trips(d, {d.file("stack")}, test::read_file(d.file("ref.raw"))));
}

TEST(TiffReader, GlobPatternSelectsTheSlices) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("stack"), {"--shape", "11,33,70", "--dtype", "u1", "--compression", "packbits", "--ref",
                                           d.file("ref.raw")}));
  // Another series in the same folder, of another size, that the pattern leaves out.
  ASSERT_TRUE(write_tiff(d.file("stack"), {"--shape", "2,5,5", "--dtype", "u1", "--names", "dark_{}.tif"}));
  EXPECT_TRUE(round_trips(d, {d.file("stack") + "/slice_*.tif"}, test::read_file(d.file("ref.raw"))));
  // The whole directory mixes the two sizes: a clear error naming the odd file.
  expect_input_error(d, {d.file("stack")}, {"5x5", "33"});
}

TEST(TiffReader, ExplicitListIsStackedInTheGivenOrder) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("s"), {"--shape", "4,20,30", "--dtype", "u2", "--compression", "tiff_deflate", "--ref",
                                       d.file("ref.raw")}));
  const auto ref = test::read_file(d.file("ref.raw"));
  const size_t slice = 20 * 30 * 2;
  std::vector<unsigned char> expected;
  for (int z : {3, 1, 0, 2})
    expected.insert(expected.end(), ref.begin() + long(z * slice), ref.begin() + long((z + 1) * slice));
  EXPECT_TRUE(round_trips(
      d, {d.file("s/slice_3.tif"), d.file("s/slice_1.tif"), d.file("s/slice_0.tif"), d.file("s/slice_2.tif")},
      expected));
}

TEST(TiffReader, MultiPageFileIsOneSlicePerPage) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("multi.tif"), {"--mode", "multipage", "--shape", "9,45,67", "--dtype", "u1",
                                               "--compression", "tiff_deflate", "--ref", d.file("ref.raw")}));
  EXPECT_TRUE(round_trips(d, {d.file("multi.tif")}, test::read_file(d.file("ref.raw"))));
}

TEST(TiffReader, Float32StackRoundTrips) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("stack"), {"--shape", "5,31,29", "--dtype", "f4", "--compression", "tiff_lzw", "--ref",
                                           d.file("ref.raw")}));
  EXPECT_TRUE(round_trips(d, {d.file("stack")}, test::read_file(d.file("ref.raw"))));
}

TEST(TiffReader, Int32AndBigEndianUint16RoundTrip) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("i32"), {"--shape", "3,17,19", "--dtype", "i4", "--ref", d.file("i32.raw")}));
  EXPECT_TRUE(round_trips(d, {d.file("i32")}, test::read_file(d.file("i32.raw"))));
  ASSERT_TRUE(write_tiff(d.file("be.tif"),
                         {"--mode", "multipage", "--shape", "3,17,19", "--dtype", ">u2", "--ref", d.file("be.raw")}));
  EXPECT_TRUE(round_trips(d, {d.file("be.tif")}, test::read_file(d.file("be.raw"))));
}

TEST(TiffReader, TiledSlicesRoundTrip) {
  TempDir d;
  // 50x40 is not a whole number of 16x16 tiles: the edge tiles are partial.
  ASSERT_TRUE(write_tiff(
      d.file("stack"), {"--shape", "3,40,50", "--dtype", "u2", "--tile-with-imagemagick", "--ref", d.file("ref.raw")}));
  auto r = open_volume({d.file("stack")}, ReaderOptions{});
  ASSERT_TRUE(r) << r.status().to_string();
  EXPECT_NE((*r)->info().description.find("tiled"), std::string::npos) << (*r)->info().description;
  EXPECT_TRUE(round_trips(d, {d.file("stack")}, test::read_file(d.file("ref.raw"))));
}

TEST(TiffReader, SinglePageFileIsDepthOne) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("one"), {"--shape", "1,21,23", "--dtype", "u2", "--ref", d.file("ref.raw")}));
  auto r = open_volume({d.file("one/slice_0.tif")}, ReaderOptions{});
  ASSERT_TRUE(r) << r.status().to_string();
  EXPECT_EQ((*r)->info().dims, (std::array<uint64_t, 3>{23, 21, 1}));
  EXPECT_TRUE(round_trips(d, {d.file("one/slice_0.tif")}, test::read_file(d.file("ref.raw"))));
}

TEST(TiffReader, RejectsAMissingSliceInAnExplicitList) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("s"), {"--shape", "3,10,10", "--dtype", "u1"}));
  expect_input_error(d, {d.file("s/slice_0.tif"), d.file("s/slice_7.tif"), d.file("s/slice_2.tif")},
                     {d.file("s/slice_7.tif"), "missing"});
}

TEST(TiffReader, RejectsASliceOfAnotherSize) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("s"), {"--shape", "6,30,40", "--dtype", "u2", "--odd-slice", "3:20,25"}));
  expect_input_error(d, {d.file("s")}, {d.file("s/slice_3.tif"), "20x25", "40x30"});
}

TEST(TiffReader, RejectsRgbSlices) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("rgb.tif"), {"--mode", "multipage", "--shape", "2,8,8", "--rgb"}));
  expect_input_error(d, {d.file("rgb.tif")}, {d.file("rgb.tif"), "3 samples per pixel"});
}

TEST(TiffReader, RejectsAnEmptyDirectoryAndAPatternWithoutMatches) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("s"), {"--shape", "1,4,4", "--dtype", "u1"}));
  expect_input_error(d, {d.file("s") + "/nothing_*.tif"}, {"nothing_*.tif", "no files match"});
  const std::string junk = "not a tiff";
  test::write_file(d.file("junk.tif"), junk.data(), junk.size());
  expect_input_error(d, {d.file("junk.tif")}, {d.file("junk.tif")});
}

// Pages of a multi-page file decode in parallel, one libtiff handle per thread: a damaged page is
// still reported by its number, the same one whatever the thread count, and nothing is published.
TEST(TiffReader, DamagedPageOfAMultiPageFileIsNamedWhateverTheThreads) {
  TempDir d;
  auto w =
      test::run_python("write_tiff_stack.py", {d.file("m.tif"), "--mode", "multipage", "--shape", "40,64,64", "--dtype",
                                               "u2", "--compression", "tiff_deflate", "--print-strip", "21"});
  ASSERT_EQ(w.exit_code, 0) << w.err;
  const long offset = std::stol(w.out), size = std::stol(w.out.substr(w.out.find(' ')));
  auto bytes = test::read_file(d.file("m.tif"));
  ASSERT_LE(size_t(offset + size), bytes.size());
  for (long i = size / 4; i < size / 4 + 64; ++i) bytes[size_t(offset + i)] ^= 0xa5;  // inside page 21's stream
  test::write_file(d.file("bad.tif"), bytes.data(), bytes.size());
  for (const char* threads : {"1", "2"}) {
    auto r = test::run_sokudo({"volume", d.file("bad.tif"), "--threads", threads, "-q", "-o", d.file("a.sok")});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("bad.tif page 21: strip 0 (rows from 0) cannot be decoded"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("a.sok")));
  }
  auto good = test::run_sokudo({"volume", d.file("m.tif"), "-q", "-o", d.file("good.sok")});
  EXPECT_EQ(good.exit_code, 0) << good.err;
}

TEST(TiffReader, ReadsArbitrarySlabsOfAStackAndAMultiPageFile) {
  TempDir d;
  ASSERT_TRUE(write_tiff(d.file("s"), {"--shape", "13,9,11", "--dtype", "u2", "--ref", d.file("ref.raw")}));
  ASSERT_TRUE(write_tiff(d.file("m.tif"),
                         {"--mode", "multipage", "--shape", "13,9,11", "--dtype", "u2", "--ref", d.file("ref.raw")}));
  const auto ref = test::read_file(d.file("ref.raw"));
  for (const std::string& in : {d.file("s"), d.file("m.tif")}) {
    auto r = open_volume({in}, ReaderOptions{});
    ASSERT_TRUE(r) << r.status().to_string();
    VolumeReader& v = **r;
    EXPECT_STREQ(v.format_name(), "tiff");
    EXPECT_EQ(v.info().dims, (std::array<uint64_t, 3>{11, 9, 13}));
    v.set_slab_depth(v.preferred_slab_depth());
    const uint64_t slice = 11 * 9 * 2;
    uint64_t delivered = 0;
    for (auto [z0, nz] : std::vector<std::pair<uint64_t, uint64_t>>{{0, 13}, {5, 3}, {12, 1}, {0, 2}, {2, 9}}) {
      std::vector<unsigned char> buf(nz * slice);
      ASSERT_TRUE(v.read_slab(0, z0, nz, buf.data())) << in << " z " << z0;
      EXPECT_TRUE(std::equal(buf.begin(), buf.end(), ref.begin() + long(z0 * slice)))
          << in << " z " << z0 << " +" << nz;
      delivered += nz * slice;
    }
    EXPECT_EQ(v.bytes_read(), delivered);
  }
}
