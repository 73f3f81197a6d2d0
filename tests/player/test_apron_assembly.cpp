// BrickStreamer::assemble (player/brick_streamer.cpp), the apron slot of a brick built from it and
// its 26 neighbours, against the voxels of the input itself: every slot texel (brick + one voxel
// of apron on each side) must be the input voxel at the clamped coordinate, as 16-bit unorm of the
// archive's value range. In process: the archive is converted by the library, no CLI, no device.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "formats/io/volume_readers_builtin.h"
#include "player/brick_streamer.h"
#include "shaders/config.h"
#include "tests/support/test_support.h"
#include "tools/volume_converter.h"

namespace sokudo {
namespace {

using test::TempDir;

// A u16 volume whose sides are not multiples of the brick (partial bricks at every far face),
// with a smooth part and noise, so a texel taken from the wrong neighbour or offset shows.
constexpr uint64_t X = 150, Y = 70, Z = 45;

std::vector<uint16_t> make_volume() {
  std::vector<uint16_t> v(X * Y * Z);
  std::mt19937 rng(7);
  for (uint64_t z = 0; z < Z; ++z)
    for (uint64_t y = 0; y < Y; ++y)
      for (uint64_t x = 0; x < X; ++x) v[x + X * (y + Y * z)] = uint16_t(100 + 7 * x + 13 * y + 29 * z + rng() % 50);
  return v;
}

std::string convert(const TempDir& d, const std::vector<uint16_t>& v, VolumeConvertOptions o) {
  const std::string raw = d.file("v.raw"), sok = d.file("v.sok");
  std::ofstream(raw, std::ios::binary).write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * 2));
  ReaderOptions ro;
  ro.raw_dims = std::array<uint64_t, 4>{X, Y, Z, 1};
  ro.raw_dtype = DType::kU16;
  auto reader = open_raw_volume({raw}, ro);
  EXPECT_TRUE(reader) << reader.status().to_string();
  auto w = ArchiveWriter::create(sok);
  EXPECT_TRUE(w) << w.status().to_string();
  auto s = convert_volume(*reader.value(), o, *w.value());
  EXPECT_TRUE(s) << s.status().to_string();
  EXPECT_TRUE(w.value()->publish());
  return sok;
}

// The unorm the slot must hold for a physical value, written out from the definition.
uint16_t unorm(double v, double lo, double hi) {
  const double n = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  return uint16_t(std::floor(n * 65535.0 + 0.5));
}

// Checks every texel of the slot of brick (bx, by, bz) of level `level` against `ref` (that
// level's voxels, dims d), returning the number of mismatches (reporting the first).
uint64_t check_slot(BrickStreamer& s, const VolumeView& view, uint32_t level, const uint64_t b[3],
                    const std::vector<double>& ref, const uint64_t d[3], double lo, double hi) {
  const auto& L = view.level(0, level);
  const BrickKey key{0, level, b[0] + L.grid[0] * (b[1] + L.grid[1] * b[2])};
  const StreamedBrick sb = s.assemble(key);
  EXPECT_FALSE(sb.failed) << sb.error;
  EXPECT_EQ(sb.voxels.size(), size_t(SOKUDO_SLOT_X) * SOKUDO_SLOT_Y * SOKUDO_SLOT_Z);
  const int64_t B[3] = {SOKUDO_BRICK_X, SOKUDO_BRICK_Y, SOKUDO_BRICK_Z};
  uint64_t bad = 0;
  size_t i = 0;
  for (int64_t k = -1; k <= B[2]; ++k)
    for (int64_t j = -1; j <= B[1]; ++j)
      for (int64_t h = -1; h <= B[0]; ++h, ++i) {
        const int64_t p[3] = {int64_t(b[0]) * B[0] + h, int64_t(b[1]) * B[1] + j, int64_t(b[2]) * B[2] + k};
        uint64_t c[3];
        for (int a = 0; a < 3; ++a) c[a] = uint64_t(std::clamp<int64_t>(p[a], 0, int64_t(d[a]) - 1));
        const uint16_t want = unorm(ref[c[0] + d[0] * (c[1] + d[1] * c[2])], lo, hi);
        if (sb.voxels[i] != want && bad++ == 0)
          ADD_FAILURE() << "level " << level << " brick " << b[0] << "," << b[1] << "," << b[2] << " texel " << h << ","
                        << j << "," << k << ": " << sb.voxels[i] << " != " << want;
      }
  return bad;
}

TEST(ApronAssembly, EverySlotTexelIsTheClampedInputVoxelAtEveryBrickOfLevelZero) {
  TempDir d;
  const auto v = make_volume();
  const std::string sok = convert(d, v, VolumeConvertOptions{});
  auto a = Archive::open(sok);
  ASSERT_TRUE(a) << a.status().to_string();
  auto view = VolumeView::open(*a.value(), 0);
  ASSERT_TRUE(view) << view.status().to_string();
  const ValueRange r = value_range_of(view.value());
  const auto [mn, mx] = std::minmax_element(v.begin(), v.end());
  // A native u16 store: the range is the data's own, widened to the empty fill (0: nothing culled).
  const double fill = view.value().params().empty_fill;
  EXPECT_EQ(r.lo, std::min(double(*mn), fill));
  EXPECT_EQ(r.hi, std::max(double(*mx), fill));
  BrickStreamer s(view.value(), r, 1);
  const std::vector<double> ref(v.begin(), v.end());
  const uint64_t dims[3] = {X, Y, Z};
  const auto& L = view.value().level(0, 0);
  ASSERT_EQ(L.grid[0], 3u);  // 150 / 64, 70 / 32, 45 / 32 rounded up
  ASSERT_EQ(L.grid[1], 3u);
  ASSERT_EQ(L.grid[2], 2u);
  for (uint64_t bz = 0; bz < L.grid[2]; ++bz)
    for (uint64_t by = 0; by < L.grid[1]; ++by)
      for (uint64_t bx = 0; bx < L.grid[0]; ++bx) {
        const uint64_t b[3] = {bx, by, bz};
        EXPECT_EQ(check_slot(s, view.value(), 0, b, ref, dims, r.lo, r.hi), 0u);
      }
}

TEST(ApronAssembly, CoarserLevelsAndCulledNeighboursReadWhatTheArchiveHolds) {
  TempDir d;
  auto v = make_volume();
  // A block of background (culled as empty: read back as the empty fill) next to data.
  for (uint64_t z = 0; z < Z; ++z)
    for (uint64_t y = 0; y < 32; ++y)
      for (uint64_t x = 0; x < 64; ++x) v[x + X * (y + Y * z)] = 3;
  VolumeConvertOptions o;
  o.empty = VolumeConvertOptions::Empty::kBelow;
  o.empty_hi = 50;
  const std::string sok = convert(d, v, o);
  auto a = Archive::open(sok);
  ASSERT_TRUE(a) << a.status().to_string();
  auto view = VolumeView::open(*a.value(), 0);
  ASSERT_TRUE(view) << view.status().to_string();
  const VolumeView& vv = view.value();
  ASSERT_GE(vv.levels(), 2u);
  const ValueRange r = value_range_of(vv);
  BrickStreamer s(vv, r, 1);
  for (uint32_t level = 0; level < 2; ++level) {
    // The reference: the level's voxels as the archive's region reader returns them (physical).
    const auto& L = vv.level(0, level);
    const uint64_t dims[3] = {L.dims[0], L.dims[1], L.dims[2]};
    const uint64_t lo3[3] = {0, 0, 0};
    std::vector<uint16_t> stored(dims[0] * dims[1] * dims[2]);
    ASSERT_TRUE(vv.read_region(0, level, lo3, dims, stored.data()));
    std::vector<double> ref(stored.size());
    for (size_t i = 0; i < ref.size(); ++i) ref[i] = vv.to_physical(stored[i]);
    for (uint64_t bz = 0; bz < L.grid[2]; ++bz)
      for (uint64_t by = 0; by < L.grid[1]; ++by)
        for (uint64_t bx = 0; bx < L.grid[0]; ++bx) {
          const uint64_t b[3] = {bx, by, bz};
          EXPECT_EQ(check_slot(s, vv, level, b, ref, dims, r.lo, r.hi), 0u);
        }
  }
  // The culled block really was culled (else this test checks nothing about empty neighbours).
  EXPECT_EQ(vv.bricks(0, 0)[0].state, uint8_t(sok::BrickState::kEmpty));
}

}  // namespace
}  // namespace sokudo
