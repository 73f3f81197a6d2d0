// Bands of brick rows (--tile-rows, tools/volume_tiles.cpp) against whole slabs, through the CLI on
// raw files: the same volume parameters, level tables, brick entries (all but the payload offset)
// and payload bytes, the same sharing across time steps, for band heights that divide the rows and
// ones that do not, several dtypes and options (the histogram pre-pass included); and the same
// archive for any thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "tests/support/archive_compare.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::expect_same_bricks;
using sokudo::test::TempDir;

namespace {

// A smooth field with a background outside a cylinder, and a few special values.
template <typename T>
std::vector<T> field(uint64_t nx, uint64_t ny, uint64_t nz, uint32_t nt) {
  std::vector<T> v(size_t(nx * ny * nz * nt));
  size_t i = 0;
  for (uint32_t t = 0; t < nt; ++t)
    for (uint64_t z = 0; z < nz; ++z)
      for (uint64_t y = 0; y < ny; ++y)
        for (uint64_t x = 0; x < nx; ++x, ++i) {
          const double dx = double(x) - nx / 2.0, dy = double(y) - ny / 2.0;
          // Time step 1 repeats step 0 in its first layer of bricks: shared payloads in both layouts.
          const uint32_t tt = (t == 1 && z < 32) ? 0 : t;
          const double f = (std::sin(x / 9.0) * std::cos(y / 7.0) + std::sin(z / 5.0 + tt)) * 1000 + 1200;
          // The background varies, so empty bricks' fill sums (in double) depend on their order.
          const double background = 3 + std::sin(x * 0.37 + y * 0.11 + z);
          v[i] = T(dx * dx + dy * dy > 0.16 * double(nx * nx) ? background : f);
        }
  return v;
}

struct Case {
  const char* dtype;
  std::vector<uint64_t> dims;  // x, y, z, t
  std::vector<std::string> options;
};

void convert(const std::string& raw, const Case& c, const std::vector<std::string>& extra, const std::string& out) {
  std::string dims;
  for (uint64_t d : c.dims) dims += (dims.empty() ? "" : ",") + std::to_string(d);
  std::vector<std::string> args = {"volume", raw, "--dims", dims, "--dtype", c.dtype, "-q", "-o", out};
  args.insert(args.end(), c.options.begin(), c.options.end());
  args.insert(args.end(), extra.begin(), extra.end());
  auto r = test::run_sokudo(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

template <typename T>
void write_raw(const std::string& path, const Case& c) {
  auto v = field<T>(c.dims[0], c.dims[1], c.dims[2], uint32_t(c.dims[3]));
  if constexpr (std::is_floating_point_v<T>) {
    v[7] = NAN, v[v.size() / 2] = INFINITY, v[v.size() - 3] = T(-0.0);  // special values survive both ways
  }
  test::write_file(path, v.data(), v.size() * sizeof(T));
}

// `in` converted with whole slabs, then with each tiling of `tilings` ("R": bands of R brick rows,
// "R:C": and tiles of C brick columns): the same bricks, and every archive's extract equal to `ref`
// (the voxels the input was written from).
void expect_bands_match(const TempDir& d, const std::string& in, const std::vector<std::string>& tilings,
                        const std::string& ref) {
  for (const std::string& n : tilings) {
    SCOPED_TRACE("tiling " + n);
    const bool whole = n == "0";
    const std::string out = d.file(whole ? "whole.sok" : "tiled.sok");
    std::vector<std::string> cmd = {"volume", in, "-q", "-o", out};
    const size_t colon = n.find(':');
    if (!whole) cmd.insert(cmd.end(), {"--tile-rows", n.substr(0, colon)});
    if (colon != std::string::npos) cmd.insert(cmd.end(), {"--tile-columns", n.substr(colon + 1)});
    auto r = test::run_sokudo(cmd);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    uint64_t shared = 0;
    if (!whole) expect_same_bricks(d.file("whole.sok"), out, shared);
    auto x = test::run_sokudo({"extract", out, "-o", d.file("out.raw")});
    ASSERT_EQ(x.exit_code, 0) << x.err;
    EXPECT_EQ(test::read_file(d.file("out.raw")), test::read_file(ref));
  }
}

}  // namespace

TEST(TiledSlabs, SameBricksAsWholeSlabsForEveryBandHeight) {
  const std::vector<Case> cases = {
      {"u16", {300, 250, 77, 1}, {"--empty-below", "100"}},
      {"u16", {300, 250, 77, 1}, {"--store", "u8", "--empty", "auto"}},  // histogram pre-pass in bands
      {"f32", {131, 97, 40, 1}, {"--lod-filter", "max", "--empty-below", "0"}},
      {"f64", {300, 250, 70, 1}, {"--empty-below", "10"}},                 // fill: the sum in directory order
      {"u8", {100, 1, 33, 1}, {}},                                         // one row
      {"i16", {130, 70, 40, 3}, {"--store", "u8", "--window", "0:2400"}},  // a series sharing payloads
  };
  TempDir d;
  for (const Case& c : cases) {
    SCOPED_TRACE(std::string(c.dtype) + " " + std::to_string(c.dims[0]) + "x" + std::to_string(c.dims[1]));
    const std::string raw = d.file("in.raw");
    if (std::string(c.dtype) == "f32")
      write_raw<float>(raw, c);
    else if (std::string(c.dtype) == "f64")
      write_raw<double>(raw, c);
    else if (std::string(c.dtype) == "u8")
      write_raw<uint8_t>(raw, c);
    else if (std::string(c.dtype) == "i16")
      write_raw<int16_t>(raw, c);
    else
      write_raw<uint16_t>(raw, c);
    convert(raw, c, {}, d.file("whole.sok"));
    // Bands of several heights, and tiles of brick columns (which divide the width or not).
    const std::vector<std::vector<std::string>> tilings = {{"--tile-rows", "1"},
                                                           {"--tile-rows", "3"},
                                                           {"--tile-rows", "4"},
                                                           {"--tile-rows", "1000"},
                                                           {"--tile-rows", "1", "--tile-columns", "1"},
                                                           {"--tile-rows", "3", "--tile-columns", "2"},
                                                           {"--tile-columns", "3"}};
    for (const auto& tiling : tilings) {
      std::string label;
      for (const auto& a : tiling) label += a + " ";
      SCOPED_TRACE(label);
      convert(raw, c, tiling, d.file("tiled.sok"));
      uint64_t shared = 0;
      expect_same_bricks(d.file("whole.sok"), d.file("tiled.sok"), shared);
      if (c.dims[3] > 1) {
        EXPECT_GT(shared, 0u) << "the series should share payloads";
      }
      auto v = test::run_sokudo({"verify", d.file("tiled.sok"), "-q"});
      EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
    }
  }
}

// Band order depends on the band height alone: one thread or two, the same bytes.
TEST(TiledSlabs, SameArchiveForAnyThreadCount) {
  TempDir d;
  const Case c{"u16", {300, 250, 77, 1}, {"--empty-below", "100", "--tile-rows", "2"}};
  write_raw<uint16_t>(d.file("in.raw"), c);
  convert(d.file("in.raw"), c, {"--threads", "1"}, d.file("t1.sok"));
  convert(d.file("in.raw"), c, {"--threads", "2"}, d.file("t2.sok"));
  EXPECT_EQ(test::read_file(d.file("t1.sok")), test::read_file(d.file("t2.sok")));
}

// The summary says the slabs were read in bands; a reader that cannot read bands is refused by
// name when bands are asked for, and nothing is published.
TEST(TiledSlabs, SummaryReportsBandsAndReadersWithoutBandsAreRefused) {
  TempDir d;
  const Case c{"u16", {300, 250, 77, 1}, {}};
  write_raw<uint16_t>(d.file("in.raw"), c);
  auto r = test::run_sokudo({"volume", d.file("in.raw"), "--dims", "300,250,77", "--dtype", "u16", "--tile-rows", "2",
                             "-o", d.file("a.sok"), "--summary-json", d.file("a.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("bands of 2 brick rows (64 voxel rows)"), std::string::npos) << r.out;
  const auto json = test::read_file(d.file("a.json"));
  EXPECT_NE(std::string(json.begin(), json.end()).find("\"tile_rows\": 2"), std::string::npos);
  const std::string nii = test::test_data("volumes/ch2better.nii.gz");
  ASSERT_FALSE(nii.empty());
  auto n = test::run_sokudo({"volume", nii, "--tile-rows", "1", "-q", "-o", d.file("n.sok")});
  EXPECT_EQ(n.exit_code, 2) << n.err;
  EXPECT_NE(n.err.find("nifti input cannot be read in bands of rows"), std::string::npos) << n.err;
  EXPECT_FALSE(test::file_exists(d.file("n.sok")));
}

// HDF5 in bands: gzip + shuffle in 64^3 chunks and in chunks that bands cut unevenly, and a
// big-endian 4D series (the direct chunk path, decoded chunks kept between bands; also in tiles of
// brick columns); szip chunks
// (H5Dread: the direct path leaves szip to libhdf5) and contiguous: the same bricks as whole
// slabs, extracts equal to what h5py wrote.
TEST(TiledSlabs, Hdf5BandsMatchWholeSlabsAndTheFile) {
  TempDir d;
  const std::vector<std::vector<std::string>> layouts = {
      {"--shape", "70,200,150", "--dtype", "u2", "--chunks", "64,64,64", "--gzip", "1", "--shuffle"},
      {"--shape", "70,200,150", "--dtype", "u2", "--chunks", "16,48,40", "--gzip", "1"},
      {"--shape", "2,40,100,90", "--dtype", ">i2", "--chunks", "1,16,32,32", "--gzip", "1", "--shuffle"},
      {"--shape", "40,100,90", "--dtype", "u2", "--chunks", "16,32,32", "--szip"},
      {"--shape", "70,200,150", "--dtype", "u2"},
  };
  for (const auto& layout : layouts) {
    std::vector<std::string> args = {"--ref", d.file("ref.raw")};
    args.insert(args.end(), layout.begin(), layout.end());
    ASSERT_TRUE(test::write_hdf5(d.file("in.h5"), args));
    SCOPED_TRACE(layout.size() > 4 ? layout[4] + " " + layout[5] : "contiguous");
    const bool direct = layout.size() > 6 && layout[6] == "--gzip";  // columns: the direct chunk path only
    expect_bands_match(
        d, d.file("in.h5"),
        direct ? std::vector<std::string>{"0", "1", "3", "1:1", "3:2"} : std::vector<std::string>{"0", "1", "3"},
        d.file("ref.raw"));
  }
}

// TIFF stacks in bands: uncompressed strips (read row by row), deflate strips (decoded where they
// meet the band), a multi-page file and 16x16 tiles: the same bricks as whole slabs, extracts
// equal to the slices written.
TEST(TiffBands, StripsTilesAndPagesMatchWholeSlabsAndTheFiles) {
  TempDir d;
  const std::vector<std::vector<std::string>> layouts = {
      {"--compression", "raw"},
      {"--compression", "tiff_deflate"},
      {"--mode", "multipage", "--compression", "tiff_lzw"},
      {"--tile-with-imagemagick"},
  };
  int n = 0;
  for (const auto& layout : layouts) {
    const bool multipage = layout.size() > 1 && layout[1] == "multipage";
    const std::string in = d.file("stack" + std::to_string(n++) + (multipage ? ".tif" : ""));
    std::vector<std::string> args = {in, "--shape", "40,150,130", "--dtype", "u2", "--ref", d.file("ref.raw")};
    args.insert(args.end(), layout.begin(), layout.end());
    auto w = test::run_python("write_tiff_stack.py", args);
    ASSERT_EQ(w.exit_code, 0) << w.err;
    SCOPED_TRACE(layout.back());
    expect_bands_match(d, in, {"0", "1", "3"}, d.file("ref.raw"));
  }
}

// Compressed strips too large to buffer one per slice (3000-row single-strip deflate slices, 18 MB
// decoded): a band is decoded row by row from the strip's start, the same voxels as whole slabs.
TEST(TiffBands, HugeCompressedStripsAreReadRowByRow) {
  TempDir d;
  auto w = test::run_python("write_tiff_stack.py", {d.file("stack"), "--shape", "2,3000,3000", "--dtype", "u2",
                                                    "--one-strip-with-imagemagick", "--ref", d.file("ref.raw")});
  ASSERT_EQ(w.exit_code, 0) << w.err;
  expect_bands_match(d, d.file("stack"), {"0", "30"}, d.file("ref.raw"));
}
