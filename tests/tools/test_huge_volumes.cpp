// Volumes far past 2^32 voxels, with no input on disk: a procedural VolumeReader (a few boxes of
// an analytic function in an otherwise zero volume) feeds the real conversion engine, and the
// archive's level tables, brick states, payload offsets and decoded values are checked against
// counts and values computed here independently (repeated ceil-halving and brick ranges of the
// boxes in 64-bit integers, the function itself). Mostly-empty volumes keep the archives small.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <set>
#include <tuple>
#include <vector>

#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"
#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"
#include "formats/archive/volume_view.h"
#include "formats/io/volume_reader.h"
#include "tests/support/test_support.h"
#include "tools/volume_converter.h"
#include "tools/volume_engine.h"

using namespace sokudo;
using sokudo::test::TempDir;

namespace {

struct Box {
  uint64_t lo[3], hi[3];  // level-0 voxels [lo, hi)
};

// The analytic function inside the boxes: 100..250, never constant over a brick. The archives
// are built with the max LOD filter, so a coarse brick is non-empty exactly where a box reaches.
uint8_t fn(uint64_t x, uint64_t y, uint64_t z) { return uint8_t(100 + (x * 7 + y * 13 + z * 29) % 151); }

bool inside(const std::vector<Box>& boxes, uint64_t x, uint64_t y, uint64_t z) {
  for (const Box& b : boxes)
    if (x >= b.lo[0] && x < b.hi[0] && y >= b.lo[1] && y < b.hi[1] && z >= b.lo[2] && z < b.hi[2]) return true;
  return false;
}

uint8_t value_at(const std::vector<Box>& boxes, uint64_t x, uint64_t y, uint64_t z) {
  return inside(boxes, x, y, z) ? fn(x, y, z) : 0;
}

// A u8 volume that is zero except inside `boxes`; it needs no file and little time per slab.
class ProceduralReader : public VolumeReader {
 public:
  ProceduralReader(std::array<uint64_t, 3> dims, std::vector<Box> boxes) : boxes_(std::move(boxes)) {
    info_.dims = dims;
    info_.dtype = DType::kU8;
    info_.description = "procedural boxes";
  }
  const VolumeInfo& info() const override { return info_; }
  const char* format_name() const override { return "procedural"; }
  Status read_slab(uint32_t, uint64_t z0, uint64_t nz, void* dst) override {
    const uint64_t nx = info_.dims[0], ny = info_.dims[1];
    auto* out = static_cast<uint8_t*>(dst);
    std::memset(out, 0, size_t(nx * ny * nz));
    for (const Box& b : boxes_) {
      for (uint64_t z = std::max(z0, b.lo[2]); z < std::min(z0 + nz, b.hi[2]); ++z)
        for (uint64_t y = b.lo[1]; y < b.hi[1]; ++y)
          for (uint64_t x = b.lo[0]; x < b.hi[0]; ++x) out[(z - z0) * nx * ny + y * nx + x] = fn(x, y, z);
    }
    slabs_.push_back({z0, nz});
    return Status::ok();
  }
  bool reads_bands() const override { return true; }
  Status read_band(uint32_t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst) override {
    const uint64_t nx = info_.dims[0];
    auto* out = static_cast<uint8_t*>(dst);
    std::memset(out, 0, size_t(nx * ny * nz));
    for (const Box& b : boxes_) {
      for (uint64_t z = std::max(z0, b.lo[2]); z < std::min(z0 + nz, b.hi[2]); ++z)
        for (uint64_t y = std::max(y0, b.lo[1]); y < std::min(y0 + ny, b.hi[1]); ++y)
          for (uint64_t x = b.lo[0]; x < b.hi[0]; ++x) out[((z - z0) * ny + (y - y0)) * nx + x] = fn(x, y, z);
    }
    band_voxels_ += nx * ny * nz;
    return Status::ok();
  }
  std::vector<std::pair<uint64_t, uint64_t>> slabs_;
  uint64_t band_voxels_ = 0;

 private:
  VolumeInfo info_;
  std::vector<Box> boxes_;
};

// Reference level dims: ceil-halving in 64 bits until one brick holds the level.
std::vector<std::array<uint64_t, 3>> reference_levels(const std::array<uint64_t, 3>& d0) {
  std::vector<std::array<uint64_t, 3>> out{d0};
  while (out.back()[0] > 64 || out.back()[1] > 32 || out.back()[2] > 32) {
    auto d = out.back();
    for (auto& v : d) v = (v + 1) / 2;
    out.push_back(d);
  }
  return out;
}

// Bricks of level `level` that hold a voxel of some box: (bx, by, bz).
std::set<std::tuple<uint64_t, uint64_t, uint64_t>> touched_bricks(const std::vector<Box>& boxes, uint32_t level) {
  std::set<std::tuple<uint64_t, uint64_t, uint64_t>> s;
  const uint64_t bs[3] = {64, 32, 32};
  for (const Box& b : boxes) {
    uint64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = (b.lo[a] >> level) / bs[a];        // level-L voxel holding the first level-0 voxel
      hi[a] = ((b.hi[a] - 1) >> level) / bs[a];  // and the last
    }
    for (uint64_t z = lo[2]; z <= hi[2]; ++z)
      for (uint64_t y = lo[1]; y <= hi[1]; ++y)
        for (uint64_t x = lo[0]; x <= hi[0]; ++x) s.insert({x, y, z});
  }
  return s;
}

// Checks every (level, brick) of the archive against the references; decodes every stored
// level-0 brick and compares each voxel of its true extent with the function.
void check_archive(const std::string& path, const std::array<uint64_t, 3>& dims, const std::vector<Box>& boxes) {
  auto a = Archive::open(path);
  ASSERT_TRUE(a.is_ok()) << a.status().message();
  auto v = VolumeView::open(**a, 0);
  ASSERT_TRUE(v.is_ok()) << v.status().message();
  const auto ref = reference_levels(dims);
  ASSERT_EQ(v->levels(), ref.size());
  for (int i = 0; i < 3; ++i) EXPECT_EQ(v->params().dims[i], dims[i]);
  uint64_t last_end = 0;
  std::set<uint64_t> offsets;
  for (uint32_t l = 0; l < v->levels(); ++l) {
    const sok::LevelRecord& L = v->level(0, l);
    const uint64_t g[3] = {(ref[l][0] + 63) / 64, (ref[l][1] + 31) / 32, (ref[l][2] + 31) / 32};
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(L.dims[i], ref[l][i]) << "level " << l;
      EXPECT_EQ(L.grid[i], g[i]) << "level " << l;
    }
    ASSERT_EQ(L.brick_count, g[0] * g[1] * g[2]) << "level " << l;
    const auto touched = touched_bricks(boxes, l);
    EXPECT_EQ(L.stored_count, touched.size()) << "level " << l;
    EXPECT_EQ(L.constant_count, 0u) << "level " << l;
    EXPECT_EQ(L.empty_count, L.brick_count - touched.size()) << "level " << l;
    const auto dir = v->bricks(0, l);
    ASSERT_EQ(dir.size(), L.brick_count);
    for (const auto& [bx, by, bz] : touched) {
      const uint64_t idx = bx + g[0] * (by + g[1] * bz);
      const sok::BrickEntry& e = dir[idx];
      ASSERT_EQ(e.state, uint8_t(sok::BrickState::kStored))
          << "level " << l << " brick " << bx << "," << by << "," << bz;
      EXPECT_EQ(e.offset % sok::kPayloadAlignment, 0u);
      EXPECT_TRUE(offsets.insert(e.offset).second) << "two bricks share offset " << e.offset;
      last_end = std::max(last_end, e.offset + e.stored_size);
      const uint64_t ext[3] = {std::min<uint64_t>(64, ref[l][0] - bx * 64), std::min<uint64_t>(32, ref[l][1] - by * 32),
                               std::min<uint64_t>(32, ref[l][2] - bz * 32)};
      for (int i = 0; i < 3; ++i) EXPECT_EQ(e.extent[i], ext[i]);
      EXPECT_GE(e.max, 100.0);
      EXPECT_LE(e.max, 250.0);
      if (l != 0) continue;
      std::vector<uint8_t> brick(sok::kBrickVoxels);
      ASSERT_TRUE(v->decode_brick(0, 0, idx, brick.data()).is_ok());
      uint64_t mismatches = 0, nonzero = 0;
      for (uint64_t z = 0; z < ext[2]; ++z)
        for (uint64_t y = 0; y < ext[1]; ++y)
          for (uint64_t x = 0; x < ext[0]; ++x) {
            const uint8_t want = value_at(boxes, bx * 64 + x, by * 32 + y, bz * 32 + z);
            const uint8_t got = brick[(z * 32 + y) * 64 + x];
            mismatches += got != want;
            nonzero += want != 0;
          }
      EXPECT_EQ(mismatches, 0u) << "level-0 brick " << bx << "," << by << "," << bz;
      EXPECT_EQ(e.occupied, nonzero) << "level-0 brick " << bx << "," << by << "," << bz;
    }
    // A brick touched by no box is empty and reads as zero.
    for (uint64_t idx : {uint64_t(0), L.brick_count / 2 + 1, L.brick_count - 1}) {
      if (idx >= L.brick_count) continue;
      const uint64_t bx = idx % g[0], by = idx / g[0] % g[1], bz = idx / (g[0] * g[1]);
      if (touched.count({bx, by, bz})) continue;
      EXPECT_EQ(dir[idx].state, uint8_t(sok::BrickState::kEmpty)) << "level " << l << " brick " << idx;
    }
  }
  EXPECT_LE(last_end, (*a)->file_size());
  // Level 1 against the max of the level-0 function over each voxel's children, on the voxels
  // of the first box and its surroundings, through read_region.
  const Box& b0 = boxes.front();
  const uint64_t lo[3] = {b0.lo[0] / 2, b0.lo[1] / 2, b0.lo[2] / 2};
  const uint64_t hi[3] = {std::min(ref[1][0], b0.hi[0] / 2 + 2), std::min(ref[1][1], b0.hi[1] / 2 + 2),
                          std::min(ref[1][2], b0.hi[2] / 2 + 2)};
  std::vector<uint8_t> region((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]));
  ASSERT_TRUE(v->read_region(0, 1, lo, hi, region.data()).is_ok());
  uint64_t bad = 0, i = 0;
  for (uint64_t z = lo[2]; z < hi[2]; ++z)
    for (uint64_t y = lo[1]; y < hi[1]; ++y)
      for (uint64_t x = lo[0]; x < hi[0]; ++x, ++i) {
        uint8_t mx = 0;
        for (uint64_t c = 0; c < 8; ++c) {
          const uint64_t cx = 2 * x + (c & 1), cy = 2 * y + (c >> 1 & 1), cz = 2 * z + (c >> 2);
          if (cx < dims[0] && cy < dims[1] && cz < dims[2]) mx = std::max(mx, value_at(boxes, cx, cy, cz));
        }
        bad += region[i] != mx;
      }
  EXPECT_EQ(bad, 0u) << "level-1 voxels differing from the max of their children";
}

Result<VolumeConvertSummary> convert(ProceduralReader& r, const std::string& out, uint64_t tile_rows = 0) {
  VolumeConvertOptions o;
  o.tile_rows = tile_rows;
  o.empty = VolumeConvertOptions::Empty::kBelow;  // zero bricks are empty
  o.empty_hi = 0;
  o.lod_filter = sok::LodFilter::kMax;
  auto w = ArchiveWriter::create(out);
  if (!w) return w.status();
  auto s = convert_volume(r, o, **w);
  if (!s) return s.status();
  SOKUDO_TRY((*w)->publish());
  return s;
}

}  // namespace

// 1062 x 2664 x 2664 (a coral scan, 7.5e9 voxels): level tables, brick states, offsets and values
// are exact, and every slice was read once.
TEST(Numerics, CoralSizedProceduralVolumeHasExactTablesAndValues) {
  const std::array<uint64_t, 3> dims{1062, 2664, 2664};
  ASSERT_GT(dims[0] * dims[1] * dims[2], uint64_t(1) << 32);
  const std::vector<Box> boxes = {
      {{0, 0, 0}, {70, 40, 40}},                 // the origin, across brick borders
      {{511, 1279, 1311}, {513, 1281, 1313}},    // 2x2x2 on the corner of 8 bricks
      {{1000, 2600, 2620}, {1062, 2664, 2664}},  // the far corner: partial edge bricks
  };
  TempDir d;
  ProceduralReader r(dims, boxes);
  auto s = convert(r, d.file("coral.sok"));
  ASSERT_TRUE(s.is_ok()) << s.status().message();
  uint64_t slices = 0;
  for (const auto& [z0, nz] : r.slabs_) slices += nz;
  EXPECT_EQ(slices, dims[2]);
  EXPECT_EQ(s->input_bytes, uint64_t(1062) * 2664 * 2664);
  EXPECT_EQ(s->value_min, 0.0);
  EXPECT_EQ(s->value_max, 250.0);
  check_archive(d.file("coral.sok"), dims, boxes);
  auto v = test::run_sokudo({"verify", d.file("coral.sok"), "-q"});
  EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
}

// Slices 65536 voxels wide read in bands of two brick rows (the path that converts slices too
// large to hold whole): tables and values exact against the function, as on whole slabs, with
// boxes across band borders and at the far corner; every voxel read once, the buffers bounded by
// bands (a whole-slab conversion would hold 4 GiB here).
TEST(Numerics, WideSlicesConvertedInBandsHaveExactTablesAndValues) {
  const std::array<uint64_t, 3> dims{65536, 1000, 77};
  const std::vector<Box> boxes = {
      {{0, 0, 0}, {70, 70, 40}},              // the origin, across the first band border
      {{30000, 511, 31}, {30002, 514, 34}},   // on the corner of 8 bricks and two bands
      {{65500, 950, 60}, {65536, 1000, 77}},  // the far corner: partial edge bricks
  };
  TempDir d;
  ProceduralReader r(dims, boxes);
  auto s = convert(r, d.file("wide.sok"), 2);
  ASSERT_TRUE(s.is_ok()) << s.status().message();
  EXPECT_EQ(s->tile_rows, 2u);
  EXPECT_TRUE(r.slabs_.empty());
  EXPECT_EQ(r.band_voxels_, dims[0] * dims[1] * dims[2]);
  const uint64_t whole_slab = dims[0] * dims[1] * 32;
  EXPECT_LT(s->peak_buffer_bytes, whole_slab / 2) << "bands should hold far less than one whole layer";
  check_archive(d.file("wide.sok"), dims, boxes);
  auto v = test::run_sokudo({"verify", d.file("wide.sok"), "-q"});
  EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
}

// 65536 x 65536 x 8 (2^35 voxels, one slice is exactly 2^32 voxels). A whole-slab conversion
// holds one 32-slice layer of the full x-y extent (128 GiB here); its tables are built by the engine (prepare +
// write_tables) with a few bricks stored at the far ends of the directory, and read back through the archive reader and
// the CLI.
TEST(Numerics, TwoToTheThirtyFiveVoxelTablesAreExactAndReadable) {
  const std::array<uint64_t, 3> dims{65536, 65536, 8};
  const auto ref = reference_levels(dims);
  ProceduralReader r(dims, {});
  VolumeConvertOptions o;
  o.empty = VolumeConvertOptions::Empty::kBelow;
  o.empty_hi = 0;
  VolumeEngine e(r, o);
  ASSERT_TRUE(e.prepare(1, nullptr).is_ok());
  ASSERT_EQ(e.levels(), ref.size());
  auto dirs = e.empty_directories();
  ASSERT_EQ(dirs.size(), ref.size());
  TempDir d;
  auto w = ArchiveWriter::create(d.file("wide.sok"));
  ASSERT_TRUE(w.is_ok());
  // Level-0 bricks stored: the first, the last, and the first of the second half (index 2^20,
  // past 2^32 voxels into the level); every other brick empty.
  const uint64_t g0 = 65536 / 64, g1 = 65536 / 32;
  ASSERT_EQ(dirs[0].size(), g0 * g1);
  const std::vector<uint64_t> stored = {0, g0 * g1 / 2, g0 * g1 - 1};
  BrickEncoder enc(sok::Codec::kZstd, 1);
  for (uint64_t idx : stored) {
    const uint64_t bx = idx % g0, by = idx / g0;
    std::vector<uint8_t> brick(sok::kBrickVoxels);
    for (uint64_t z = 0; z < 32; ++z)
      for (uint64_t y = 0; y < 32; ++y)
        for (uint64_t x = 0; x < 64; ++x)
          brick[(z * 32 + y) * 64 + x] = z < 8 ? fn(bx * 64 + x, by * 32 + y, z) : fn(bx * 64 + x, by * 32 + y, 7);
    std::vector<unsigned char> payload;
    sok::BrickEntry be = dirs[0][idx];
    be.codec = uint8_t(enc.encode(brick.data(), brick.size(), payload));
    auto off = (*w)->append_payload(payload.data(), payload.size());
    ASSERT_TRUE(off.is_ok());
    be.offset = *off;
    be.stored_size = uint32_t(payload.size());
    be.checksum = checksum64(payload.data(), payload.size());
    be.state = uint8_t(sok::BrickState::kStored);
    be.extent[0] = 64, be.extent[1] = 32, be.extent[2] = 8;
    be.min = 100, be.max = 250, be.mean = 175, be.occupied = 64 * 32 * 8;
    dirs[0].set(idx, be);
  }
  // Every other brick keeps the absent entry: empty (zero lies in the band), extent its own.
  for (const auto& dir : dirs) ASSERT_EQ(dir.absent().state, uint8_t(sok::BrickState::kEmpty));
  MappingStats m;
  m.any_finite = true, m.value_min = 0, m.value_max = 250;
  ASSERT_TRUE(e.write_tables(**w, dirs, m, 0, 0).is_ok());
  ASSERT_TRUE((*w)->publish().is_ok());

  auto a = Archive::open(d.file("wide.sok"));
  ASSERT_TRUE(a.is_ok()) << a.status().message();
  auto v = VolumeView::open(**a, 0);
  ASSERT_TRUE(v.is_ok()) << v.status().message();
  ASSERT_EQ(v->levels(), ref.size());
  uint64_t bricks_all = 0;
  for (uint32_t l = 0; l < v->levels(); ++l) {
    const sok::LevelRecord& L = v->level(0, l);
    const uint64_t g[3] = {(ref[l][0] + 63) / 64, (ref[l][1] + 31) / 32, (ref[l][2] + 31) / 32};
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(L.dims[i], ref[l][i]) << "level " << l;
      EXPECT_EQ(L.grid[i], g[i]) << "level " << l;
    }
    EXPECT_EQ(L.brick_count, g[0] * g[1] * g[2]);
    EXPECT_EQ(L.stored_count, l == 0 ? stored.size() : 0u);
    EXPECT_EQ(L.empty_count + L.stored_count, L.brick_count);
    bricks_all += L.brick_count;
  }
  // The sum over levels by the closed form for this shape: z stays one brick, x and y halve.
  uint64_t closed = 0;
  for (uint64_t gx = 1024, gy = 2048;; gx = std::max<uint64_t>(1, gx / 2), gy = std::max<uint64_t>(1, gy / 2)) {
    closed += gx * gy;
    if (gx == 1 && gy == 1) break;
  }
  EXPECT_EQ(bricks_all, closed);
  // The far corner voxel through read_region: linear offsets past 2^32 inside the level.
  for (uint64_t idx : stored) {
    const uint64_t x0 = idx % g0 * 64 + 63, y0 = idx / g0 * 32 + 31;
    const uint64_t lo[3] = {x0, y0, 7}, hi[3] = {x0 + 1, y0 + 1, 8};
    uint8_t got = 0;
    ASSERT_TRUE(v->read_region(0, 0, lo, hi, &got).is_ok());
    EXPECT_EQ(got, fn(x0, y0, 7)) << "brick " << idx;
  }
  const uint64_t lo[3] = {65536 - 70, 65535, 0}, hi[3] = {65536 - 60, 65536, 8};
  std::vector<uint8_t> strip(10 * 8);
  ASSERT_TRUE(v->read_region(0, 0, lo, hi, strip.data()).is_ok());
  for (uint64_t z = 0; z < 8; ++z)
    for (uint64_t x = 0; x < 10; ++x) {
      const uint64_t gx = lo[0] + x;  // bricks 1022 (empty) and 1023 (stored) of the last row
      const uint8_t want = gx >= 65536 - 64 ? fn(gx, 65535, z) : 0;
      EXPECT_EQ(strip[z * 10 + x], want) << gx << "," << z;
    }
  auto vr = test::run_sokudo({"verify", d.file("wide.sok"), "-q"});
  EXPECT_EQ(vr.exit_code, 0) << vr.out << vr.err;
}

// Rows of 2^32 voxels through the CLI (a sparse 2 TiB raw file: no disk used). Even one band of
// one brick row would need about 20 TiB of buffers; the automatic tiles cut the rows into columns
// instead, and the reader's holes are skipped unread: the archive is all absent bricks, verifies,
// and reads back zero (native, and a quantized store whose pre-pass reads the same tiles). Asked
// for whole-width bands, the conversion is refused before any buffer is allocated, with a message
// naming the file and the memory it would need, exit 2, nothing published (it used to abort with
// an uncaught std::bad_alloc).
TEST(Numerics, VolumeTooWideForMemoryIsTiledOrRefusedBeforeAllocating) {
  TempDir d;
  const std::string raw = d.file("wide.raw");
  ASSERT_EQ(test::run_command("truncate -s 2199023255552 " + test::shell_quote(raw)).exit_code, 0);
  for (const std::vector<std::string>& extra :
       {std::vector<std::string>{}, std::vector<std::string>{"--store", "u8"}}) {
    std::vector<std::string> args = {"volume", raw,  "--dims", "4294967296,64,8", "--dtype",
                                     "u8",     "-q", "-o",     d.file("wide.sok")};
    args.insert(args.end(), extra.begin(), extra.end());
    auto whole = args;
    whole.insert(whole.end(), {"--tile-rows", "1", "--tile-columns", "67108864"});
    auto r = test::run_sokudo(whole);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find(raw), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("GiB of conversion buffers"), std::string::npos) << r.err;
    EXPECT_FALSE(test::file_exists(d.file("wide.sok")));

    r = test::run_sokudo(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    auto a = Archive::open(d.file("wide.sok"));
    ASSERT_TRUE(a.is_ok()) << a.status().message();
    auto v = VolumeView::open(**a, 0);
    ASSERT_TRUE(v.is_ok()) << v.status().message();
    EXPECT_EQ(v->bricks(0, 0).absent_bricks(), uint64_t(67108864) * 2) << "every brick absent";
    const uint64_t lo[3] = {4294967296 - 100, 30, 3}, hi[3] = {4294967296, 34, 5};
    std::vector<uint8_t> got(100 * 4 * 2, 0xff);
    ASSERT_TRUE(v->read_region(0, 0, lo, hi, got.data()).is_ok());
    EXPECT_EQ(std::count(got.begin(), got.end(), 0), ptrdiff_t(got.size()));
    auto vr = test::run_sokudo({"verify", d.file("wide.sok"), "-q"});
    EXPECT_EQ(vr.exit_code, 0) << vr.out << vr.err;
    std::remove(d.file("wide.sok").c_str());
  }
}
