// skip_flags (player/brick_visibility.cpp), the empty-space skipping rules, against what the
// volume itself says a ray can meet: a brick may be skipped only when no sample a ray takes in
// it (the brick and, through filtering, one voxel of each neighbour) can contribute, and should
// be skipped whenever that holds. The volume is built from bricks of two known classes (values
// 100..400 and 700..1000), so the expectation comes from the class map, not from the code's own
// tables. In process: the archive is converted by the library, no CLI, no device.
#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "formats/archive/archive_reader.h"
#include "formats/archive/volume_view.h"
#include "formats/io/volume_readers_builtin.h"
#include "player/brick_visibility.h"
#include "player/transfer_function.h"
#include "shaders/config.h"
#include "tests/support/test_support.h"
#include "tools/volume_converter.h"

namespace sokudo {
namespace {

using test::TempDir;

constexpr uint32_t GX = 4, GY = 3, GZ = 3;  // bricks
constexpr uint64_t X = GX * 64, Y = GY * 32, Z = GZ * 32;

struct Volume {
  std::vector<uint8_t> high;  // per brick: 1 = values 700..1000, 0 = values 100..400
  std::string sok;
};

// Random classes, or with `one_high` only brick (1, 1, 1) high.
Volume make(const TempDir& d, bool one_high = false) {
  Volume v;
  std::mt19937 rng(11);
  v.high.resize(GX * GY * GZ);
  for (auto& h : v.high) h = rng() % 3 == 0;
  if (one_high) {
    std::fill(v.high.begin(), v.high.end(), 0);
    v.high[1 + GX * (1 + GY * 1)] = 1;
  }
  std::vector<uint16_t> vox(X * Y * Z);
  for (uint64_t z = 0; z < Z; ++z)
    for (uint64_t y = 0; y < Y; ++y)
      for (uint64_t x = 0; x < X; ++x) {
        const bool hi = v.high[x / 64 + GX * (y / 32 + GY * (z / 32))];
        vox[x + X * (y + Y * z)] = uint16_t((hi ? 700 : 100) + rng() % 301);
      }
  const std::string raw = d.file("v.raw");
  v.sok = d.file("v.sok");
  std::ofstream(raw, std::ios::binary)
      .write(reinterpret_cast<const char*>(vox.data()), std::streamsize(vox.size() * 2));
  ReaderOptions ro;
  ro.raw_dims = std::array<uint64_t, 4>{X, Y, Z, 1};
  ro.raw_dtype = DType::kU16;
  auto reader = open_raw_volume({raw}, ro);
  EXPECT_TRUE(reader) << reader.status().to_string();
  auto w = ArchiveWriter::create(v.sok);
  EXPECT_TRUE(w) << w.status().to_string();
  auto s = convert_volume(*reader.value(), VolumeConvertOptions{}, *w.value());
  EXPECT_TRUE(s) << s.status().to_string();
  EXPECT_TRUE(w.value()->publish());
  return v;
}

// Classes of the brick and its existing neighbours: {any low, any high}.
std::pair<bool, bool> reach(const Volume& v, uint32_t bx, uint32_t by, uint32_t bz) {
  bool lo = false, hi = false;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = int(bx) + dx, y = int(by) + dy, z = int(bz) + dz;
        if (x < 0 || y < 0 || z < 0 || x >= int(GX) || y >= int(GY) || z >= int(GZ)) continue;
        (v.high[size_t(x + GX * (y + GY * z))] ? hi : lo) = true;
      }
  return {lo, hi};
}

// Expected flag of every level-0 brick under `rule_of(low reachable, high reachable)`.
template <class F>
void expect_flags(const Volume& v, const std::vector<uint8_t>& flags, F skip_when, const char* what) {
  uint32_t skipped = 0, kept = 0;
  for (uint32_t bz = 0; bz < GZ; ++bz)
    for (uint32_t by = 0; by < GY; ++by)
      for (uint32_t bx = 0; bx < GX; ++bx) {
        const auto [lo, hi] = reach(v, bx, by, bz);
        const bool want = skip_when(lo, hi);
        EXPECT_EQ(bool(flags[bx + GX * (by + GY * bz)]), want) << what << ": brick " << bx << "," << by << "," << bz;
        (want ? skipped : kept) += 1;
      }
  // Both outcomes occur, so the check can fail either way.
  EXPECT_GT(skipped, 0u) << what;
  EXPECT_GT(kept, 0u) << what;
}

class SkipRules : public ::testing::Test {
 protected:
  void SetUp() override {
    vol_ = make(dir_);
    auto a = Archive::open(vol_.sok);
    ASSERT_TRUE(a) << a.status().to_string();
    archive_ = std::move(a.value());
    auto view = VolumeView::open(*archive_, 0);
    ASSERT_TRUE(view) << view.status().to_string();
    view_.emplace(std::move(view.value()));
    ASSERT_EQ(view_->level(0, 0).grid[0], GX);
    table_ = std::make_unique<BrickTable>(*view_, 0);
  }
  TempDir dir_;
  Volume vol_;
  std::unique_ptr<Archive> archive_;
  std::optional<VolumeView> view_;
  std::unique_ptr<BrickTable> table_;
};

TEST_F(SkipRules, IsoSkipsExactlyTheBricksWhoseReachIsAllOnOneSideOfTheSurface) {
  SkipRule r;
  r.mode = SOKUDO_MODE_ISO, r.lo = 0, r.hi = 1000, r.iso = 550;
  expect_flags(
      vol_, skip_flags(*table_, r), [](bool lo, bool hi) { return !(lo && hi); }, "iso 550");
}

TEST_F(SkipRules, MipSkipsExactlyTheBricksThatCannotRiseAboveTheWindow) {
  SkipRule r;
  r.mode = SOKUDO_MODE_MIP, r.lo = 500, r.hi = 1000;
  expect_flags(
      vol_, skip_flags(*table_, r), [](bool, bool hi) { return !hi; }, "mip window 500:1000");
}

TEST_F(SkipRules, DvrSkipsExactlyTheBricksTheTransferFunctionMakesTransparent) {
  // Transparent below the middle of the window, opaque above: a low brick (<= 400 of 0..1000)
  // whose neighbours are all low is invisible; any high neighbour can be sampled through filtering.
  TransferFunction tf;
  for (size_t i = 0; i < 256; ++i) tf.rgba[i] = {1, 1, 1, i < 128 ? 0.f : 1.f};
  SkipRule r;
  r.mode = SOKUDO_MODE_DVR, r.lo = 0, r.hi = 1000, r.tf = &tf;
  expect_flags(
      vol_, skip_flags(*table_, r), [](bool, bool hi) { return !hi; }, "dvr half-transparent");
  // An opaque transfer function leaves nothing to skip; so does turning skipping off.
  for (auto& e : tf.rgba) e[3] = 0.01f;
  for (uint8_t f : skip_flags(*table_, r)) EXPECT_EQ(f, 0);
  SkipRule off = r;
  off.enabled = false;
  for (auto& e : tf.rgba) e[3] = 0;
  for (uint8_t f : skip_flags(*table_, off)) EXPECT_EQ(f, 0);
}

// content_boxes: with one high brick among low ones, the level-0 box a ray must march is that
// brick and the one-voxel band around it where filtering mixes its values with the low ones, not
// the 3x3x3 bricks the dilated skip flags keep (which would make a padded volume march its empty
// surroundings); under iso 550 the high brick's own range is clear too and only the bands
// across the surface count. Disabled skipping bounds nothing.
TEST(ContentBoxes, HoldTheContributingBricksAndTheirOneVoxelBandOnly) {
  TempDir d;
  const Volume v = make(d, true);
  auto a = Archive::open(v.sok);
  ASSERT_TRUE(a) << a.status().to_string();
  auto view = VolumeView::open(**a, 0);
  ASSERT_TRUE(view) << view.status().to_string();
  const BrickTable table(*view, 0);
  SkipRule mip;
  mip.mode = SOKUDO_MODE_MIP, mip.lo = 500, mip.hi = 1000;
  SkipRule iso;
  iso.mode = SOKUDO_MODE_ISO, iso.lo = 0, iso.hi = 1000, iso.iso = 550;
  for (const SkipRule& r : {mip, iso}) {
    SCOPED_TRACE(r.mode == SOKUDO_MODE_MIP ? "mip 500:1000" : "iso 550");
    const auto boxes = content_boxes(table, skip_flags(table, r), r);
    ASSERT_EQ(boxes.size(), table.levels().size());
    const glm::dvec3 lo(63, 31, 31), hi(129, 65, 65);  // brick (1,1,1) = [64,128) x [32,64) x [32,64), one voxel more
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(boxes[0].lo[k], lo[k]) << "axis " << k;
      EXPECT_EQ(boxes[0].hi[k], hi[k]) << "axis " << k;
    }
    // Level 1's brick (0,0,0) (level-0 [0,128) x [0,64) x [0,64)) holds the high brick: that
    // brick, and the band of one level-1 voxel (two level-0 ones) of its low neighbours.
    ASSERT_GT(boxes.size(), 1u);
    EXPECT_EQ(boxes[1].lo, glm::dvec3(0));
    EXPECT_EQ(boxes[1].hi, glm::dvec3(130, 66, 66));
  }
  SkipRule off = mip;
  off.enabled = false;
  const auto all = content_boxes(table, skip_flags(table, off), off);
  EXPECT_EQ(all[0].lo, glm::dvec3(0));
  EXPECT_EQ(all[0].hi, glm::dvec3(X, Y, Z));
}

}  // namespace
}  // namespace sokudo
