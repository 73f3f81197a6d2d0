// Paged brick directories (format 1.3) and bands of zeros never read: sparse raw files (holes)
// converted in bands, with the directory dense, paged or chosen, against the same voxels written
// out densely and converted in whole slabs; the same bricks, parameters and statistics, for value
// mappings where zero is empty, constant, clamped or quantized. Damaged page tables are refused on
// open with the cause named, and `info` exits 2.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "tests/support/archive_compare.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

struct Box {
  uint64_t lo[3], hi[3];
};

// A volume of `es`-byte voxels, zero but for `boxes` (a pattern of small non-zero values), written
// twice: every byte (dense), and only the boxes' rows into a file truncated to size (holes).
std::vector<unsigned char> write_both(const TempDir& d, const uint64_t dims[3], size_t es,
                                      const std::vector<Box>& boxes) {
  std::vector<unsigned char> v(size_t(dims[0] * dims[1] * dims[2] * es), 0);
  const int fd = ::open(d.file("sparse.raw").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  EXPECT_GE(fd, 0);
  EXPECT_EQ(::ftruncate(fd, off_t(v.size())), 0);
  for (const Box& b : boxes)
    for (uint64_t z = b.lo[2]; z < b.hi[2]; ++z)
      for (uint64_t y = b.lo[1]; y < b.hi[1]; ++y) {
        const size_t at = size_t(((z * dims[1] + y) * dims[0] + b.lo[0]) * es);
        for (uint64_t x = b.lo[0]; x < b.hi[0]; ++x)
          for (size_t k = 0; k < es; ++k) v[at + (x - b.lo[0]) * es + k] = uint8_t(1 + (x * 7 + y * 3 + z + k) % 61);
        const size_t n = size_t((b.hi[0] - b.lo[0]) * es);
        EXPECT_EQ(::pwrite(fd, v.data() + at, n, off_t(at)), ssize_t(n));
      }
  ::close(fd);
  test::write_file(d.file("dense.raw"), v.data(), v.size());
  return v;
}

nlohmann::json convert(const std::string& in, const std::string& dims, const char* dtype,
                       const std::vector<std::string>& options, const std::string& out) {
  std::vector<std::string> args = {"volume", in,  "--dims",         dims,         "--dtype", dtype, "-q",
                                   "-o",     out, "--summary-json", out + ".json"};
  args.insert(args.end(), options.begin(), options.end());
  auto r = test::run_sokudo(args);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::ifstream f(out + ".json");
  return nlohmann::json::parse(f, nullptr, false)["objects"][0];
}

struct Case {
  const char* dtype;
  size_t es;
  std::vector<std::string> options;
  const char* what;
};

}  // namespace

TEST(PagedDirectory, HolesSkippedInBandsGiveTheBricksOfTheDenseWholeSlabArchive) {
  const uint64_t dims[3] = {1100, 200, 70};  // 18 x 7 x 3 bricks: two pages across x
  const std::vector<Box> boxes = {{{10, 5, 3}, {200, 40, 50}}, {{700, 150, 40}, {760, 199, 70}}};
  const std::vector<Case> cases = {
      {"u8", 1, {"--empty-below", "0"}, "zero empty"},
      {"u16", 2, {"--store", "u8", "--window", "100:3000", "--empty-below", "150"}, "zero clamped, fill 100"},
      {"u16", 2, {}, "zero constant, no band"},
      {"f32", 4, {"--empty-below", "0"}, "float zero empty"},
      {"i16", 2, {"--store", "u8", "--window", "-100:100"}, "zero quantized to a constant"},
  };
  const std::string dim_arg = "1100,200,70";
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    TempDir d;
    const auto voxels = write_both(d, dims, c.es, boxes);
    auto opts = c.options;
    opts.insert(opts.end(), {"--directory", "dense"});
    const auto ref = convert(d.file("dense.raw"), dim_arg, c.dtype, opts, d.file("ref.sok"));
    EXPECT_EQ(ref["tile_rows"], 0) << "the dense file is read in whole slabs";
    EXPECT_EQ(ref["zero_tiles"], 0);
    for (const std::vector<std::string>& extra :
         std::vector<std::vector<std::string>>{{},
                                               {"--tile-rows", "1"},
                                               {"--tile-rows", "1", "--directory", "paged"},
                                               {"--directory", "paged"},
                                               {"--tile-rows", "2", "--tile-columns", "3"}}) {
      std::string label;
      for (const auto& e : extra) label += e + " ";
      SCOPED_TRACE(label);
      auto o = c.options;
      o.insert(o.end(), extra.begin(), extra.end());
      const auto j = convert(d.file("sparse.raw"), dim_arg, c.dtype, o, d.file("sparse.sok"));
      EXPECT_GT(j["tile_rows"], 0) << "a sparse file is read in bands";
      if (!extra.empty() && extra[0] == "--tile-rows") {  // the default band holds a whole layer here
        EXPECT_GT(j["zero_tiles"], 0) << "tiles in holes are not read";
      }
      if (std::find(extra.begin(), extra.end(), "paged") != extra.end()) {
        EXPECT_GT(j["paged_directories"], 0);
      }
      uint64_t shared = 0;
      test::expect_same_bricks(d.file("ref.sok"), d.file("sparse.sok"), shared);
      auto v = test::run_sokudo({"verify", d.file("sparse.sok"), "-q"});
      EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
    }
    // The paged archive's level 0 reads back as the input.
    ASSERT_EQ(test::run_sokudo({"extract", d.file("sparse.sok"), "-o", d.file("out.raw")}).exit_code, 0);
    if (c.options.empty() || c.options[0] != "--store") {
      EXPECT_TRUE(test::read_file(d.file("out.raw")) == voxels);
    }
  }
}

// A level of 80 x 20 x 20 bricks with content in one corner: auto pages it (20 pages, one stored)
// and keeps the small coarse levels dense; regions read back exactly, inside the content and in
// the absent pages.
TEST(PagedDirectory, AutoPagesTheSparseLevelsAndRegionsReadBackExactly) {
  TempDir d;
  const uint64_t dims[3] = {5120, 640, 640};
  const std::vector<Box> boxes = {{{30, 20, 10}, {300, 90, 60}}};
  // Only the sparse file: the dense one would be 2 GiB.
  {
    const int fd = ::open(d.file("sparse.raw").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, off_t(dims[0] * dims[1] * dims[2])), 0);
    std::vector<unsigned char> row(270);
    for (uint64_t z = 10; z < 60; ++z)
      for (uint64_t y = 20; y < 90; ++y) {
        for (uint64_t x = 30; x < 300; ++x) row[x - 30] = uint8_t(1 + (x * 7 + y * 3 + z) % 61);
        ASSERT_EQ(::pwrite(fd, row.data(), row.size(), off_t((z * dims[1] + y) * dims[0] + 30)), 270);
      }
    ::close(fd);
  }
  const auto j = convert(d.file("sparse.raw"), "5120,640,640", "u8", {"--empty-below", "0"}, d.file("a.sok"));
  EXPECT_GT(j["paged_directories"], 0);
  EXPECT_LT(j["directory_bytes"].get<uint64_t>(), 80u * 20 * 20 * 64 / 2) << "level 0 dense alone would be 2 MB";
  auto info = test::run_sokudo({"info", d.file("a.sok"), "--json"});
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const auto ij = nlohmann::json::parse(info.out);
  const auto& levels = ij["objects"][0]["per_level"];
  EXPECT_EQ(levels[0]["directory"]["layout"], "paged");
  EXPECT_EQ(levels[0]["directory"]["pages"], 5 * 2 * 2);
  EXPECT_EQ(levels[0]["directory"]["pages_stored"], 1);
  EXPECT_EQ(levels[levels.size() - 1]["directory"]["layout"], "dense");
  EXPECT_EQ(ij["objects"][0]["bricks"]["stored"], 5u * 3 * 2);
  // The content box with a margin, and a box in the farthest absent page.
  for (const std::string region : {"20,10,0,310,100,70", "4000,500,600,4100,600,640"}) {
    SCOPED_TRACE(region);
    ASSERT_EQ(test::run_sokudo({"extract", d.file("a.sok"), "--region", region, "-o", d.file("r.raw")}).exit_code, 0);
    uint64_t r[6];
    std::sscanf(region.c_str(), "%lu,%lu,%lu,%lu,%lu,%lu", &r[0], &r[1], &r[2], &r[3], &r[4], &r[5]);
    const auto got = test::read_file(d.file("r.raw"));
    ASSERT_EQ(got.size(), (r[3] - r[0]) * (r[4] - r[1]) * (r[5] - r[2]));
    size_t i = 0, bad = 0;
    for (uint64_t z = r[2]; z < r[5]; ++z)
      for (uint64_t y = r[1]; y < r[4]; ++y)
        for (uint64_t x = r[0]; x < r[3]; ++x, ++i) {
          const bool in = x >= 30 && x < 300 && y >= 20 && y < 90 && z >= 10 && z < 60;
          bad += got[i] != (in ? uint8_t(1 + (x * 7 + y * 3 + z) % 61) : 0);
        }
    EXPECT_EQ(bad, 0u);
  }
  EXPECT_EQ(test::run_sokudo({"verify", d.file("a.sok"), "-q"}).exit_code, 0);
}

// Damage behind valid checksums: every inconsistency of a page table is refused on open, naming
// the level and the cause; `info` exits 2.
TEST(PagedDirectory, DamagedPageTablesAreRefusedWithTheCause) {
  TempDir d;
  const uint64_t dims[3] = {1100, 200, 70};
  write_both(d, dims, 1, {{{10, 5, 3}, {200, 40, 50}}});
  convert(d.file("sparse.raw"), "1100,200,70", "u8", {"--empty-below", "0", "--directory", "paged"},
          d.file("good.sok"));
  const auto good = test::load_archive(d.file("good.sok"));
  const auto tables = good.sections_of_type(uint32_t(sok::SectionType::kBrickPageTable));
  ASSERT_FALSE(tables.empty());
  const uint32_t table = tables[0], pages = table + 1;
  ASSERT_EQ(good.section(table).count, 2u);
  ASSERT_EQ(good.record<uint32_t>(table, 1), sok::kAbsentPage);
  struct Damage {
    const char* what;
    std::function<void(test::ArchiveBytes&)> apply;
    const char* expect;
  };
  const std::vector<Damage> damages = {
      {"a page index past the pages", [&](test::ArchiveBytes& a) { a.set_record<uint32_t>(table, 1, 7u); },
       "out of range or repeated"},
      {"a page used twice", [&](test::ArchiveBytes& a) { a.set_record<uint32_t>(table, 1, 0u); },
       "out of range or repeated"},
      {"a stored page nobody uses", [&](test::ArchiveBytes& a) { a.set_record<uint32_t>(table, 0, sok::kAbsentPage); },
       "not in the page table"},
      {"an absent entry with a payload",
       [&](test::ArchiveBytes& a) {
         auto e = a.record<sok::BrickEntry>(pages, 0);
         e.state = uint8_t(sok::BrickState::kStored);
         a.set_record(pages, 0, e);
       },
       "neither empty nor constant"},
      {"an absent entry with an odd occupied count",
       [&](test::ArchiveBytes& a) {
         auto e = a.record<sok::BrickEntry>(pages, 0);
         e.occupied = 5;
         a.set_record(pages, 0, e);
       },
       "occupied"},
      {"a slot beyond the grid not zero",
       [&](test::ArchiveBytes& a) {
         auto e = a.record<sok::BrickEntry>(pages, 1 + 15);  // brick x 15 of 18: inside
         a.set_record(pages, 1 + 15 * 16 * 16 + 0, e);       // (0, 0, 15): z beyond 3 bricks
       },
       "outside the brick grid"},
      {"a brick grid whose count wraps 64 bits (2^26 x 2^26 x (2^26 - 1) bricks)",
       [&](test::ArchiveBytes& a) {
         const uint64_t big[3] = {uint64_t(1) << 32, uint64_t(1) << 31, (uint64_t(1) << 31) - 32};
         sok::ObjectRecord o;
         const uint64_t at = a.header().toc_offset;
         std::memcpy(&o, a.bytes.data() + at, sizeof o);
         sok::VolumeParams vp;
         std::memcpy(&vp, o.params, sizeof vp);
         std::memcpy(vp.dims, big, sizeof big);
         std::memcpy(o.params, &vp, sizeof vp);
         std::memcpy(a.bytes.data() + at, &o, sizeof o);
         const uint32_t lt = a.sections_of_type(uint32_t(sok::SectionType::kLevelTable))[0];
         auto L = a.record<sok::LevelRecord>(lt, 0);
         for (int k = 0; k < 3; ++k) L.dims[k] = big[k], L.grid[k] = uint32_t((big[k] + (k ? 31 : 63)) / (k ? 32 : 64));
         L.brick_count = uint64_t(L.grid[0]) * L.grid[1] * L.grid[2];  // wrapped, as a crafted file would
         a.set_record(lt, 0, L);
       },
       "overflows 64 bits"},
      {"the feature flag cleared",
       [&](test::ArchiveBytes& a) {
         sok::FileHeader h = a.header();
         h.incompat_flags = 0;
         std::memcpy(a.bytes.data(), &h, sizeof h);
       },
       "does not declare"},
  };
  for (const Damage& dm : damages) {
    SCOPED_TRACE(dm.what);
    auto a = good;
    dm.apply(a);
    a.rehash();
    const std::string path = d.file("bad.sok");
    test::save_archive(path, a);
    auto ar = Archive::open(path);
    ASSERT_TRUE(ar.is_ok()) << ar.status().message();
    auto v = VolumeView::open(**ar, 0);
    ASSERT_FALSE(v.is_ok());
    EXPECT_NE(v.status().message().find(dm.expect), std::string::npos) << v.status().message();
    EXPECT_NE(v.status().message().find("level 0"), std::string::npos) << v.status().message();
    auto info = test::run_sokudo({"info", path});
    EXPECT_EQ(info.exit_code, 2) << info.err;
  }
}

// HDF5 with most chunks never written (h5py, every third chunk stored): with a zero fill value the
// input is sparse, read in tiles, and the tiles in unallocated chunks are skipped; with another fill
// value nothing is skipped. Either way the bricks are those of the same voxels as a dense raw file.
// Also 4D with two time steps per chunk, so a step that is not the first of its chunk is looked up
// by its chunk (it used to be by the step, which named odd steps all zero).
TEST(PagedDirectory, UnallocatedHdf5ChunksAreSkippedAndGiveTheDenseFilesBricks) {
  struct Shape {
    const char *shape, *chunks, *dims;
  };
  for (const Shape& sh :
       {Shape{"96,200,330", "32,32,64", "330,200,96"}, Shape{"5,40,100,150", "2,32,32,64", "150,100,40,5"}})
    for (const char* fill : {"0", "7"}) {
      SCOPED_TRACE(std::string(sh.shape) + " fill " + fill);
      TempDir d;
      ASSERT_TRUE(
          test::write_hdf5(d.file("in.h5"), {"--shape", sh.shape, "--dtype", "u2", "--chunks", sh.chunks, "--gzip", "1",
                                             "--fill", fill, "--sparse", "--ref", d.file("ref.raw")}));
      const std::vector<std::string> opts = {"--empty-below", "0", "--directory", "paged"};
      convert(d.file("ref.raw"), sh.dims, "u16", opts, d.file("ref.sok"));
      for (const std::vector<std::string>& tiling :
           std::vector<std::vector<std::string>>{{}, {"--tile-rows", "1", "--tile-columns", "1"}}) {
        SCOPED_TRACE(tiling.empty() ? "default" : "tiles of one brick");
        std::vector<std::string> args = {"volume",         d.file("in.h5"), "-q", "-o", d.file("h.sok"),
                                         "--summary-json", d.file("h.json")};
        args.insert(args.end(), opts.begin(), opts.end());
        args.insert(args.end(), tiling.begin(), tiling.end());
        auto r = test::run_sokudo(args);
        ASSERT_EQ(r.exit_code, 0) << r.err;
        std::ifstream f(d.file("h.json"));
        const auto j = nlohmann::json::parse(f, nullptr, false)["objects"][0];
        if (std::string(fill) == "0") {
          EXPECT_GT(j["tile_rows"], 0) << "two thirds of the chunks unallocated: sparse";
          if (!tiling.empty()) {
            EXPECT_GT(j["zero_tiles"], 0);
          }
        } else {
          EXPECT_EQ(j["zero_tiles"], 0) << "a non-zero fill is read";
        }
        uint64_t shared = 0;
        test::expect_same_bricks(d.file("ref.sok"), d.file("h.sok"), shared);
      }
    }
}
