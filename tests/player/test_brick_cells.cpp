// brick_cell_ranges (player/brick_cells.cpp) against a brute force over the slot block, and
// TransferFunction::clear_ends against the filtered LUT read the way the shader reads it. A cell's
// range must hold every value a trilinear sample inside the cell can read (the cell and one voxel
// around it), or a ray would leap over a sample that contributes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "player/brick_cells.h"
#include "player/transfer_function.h"
#include "shaders/config.h"

namespace sokudo {
namespace {

constexpr int X = SOKUDO_SLOT_X, Y = SOKUDO_SLOT_Y, Z = SOKUDO_SLOT_Z;

std::vector<uint16_t> random_block(uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint16_t> b(size_t(X) * Y * Z);
  for (auto& v : b) v = uint16_t(rng() % 1000 + 1000);
  return b;
}

TEST(BrickCells, RangesAreTheMinAndMaxOverEachCellAndTheVoxelAroundIt) {
  const auto block = random_block(3);
  const auto cells = brick_cell_ranges(block.data());
  ASSERT_EQ(cells.size(), size_t(SOKUDO_CELL_RECORD));
  uint16_t all_mn = 0xffff, all_mx = 0;
  for (int cz = 0; cz < SOKUDO_CELLS_Z; ++cz)
    for (int cy = 0; cy < SOKUDO_CELLS_Y; ++cy)
      for (int cx = 0; cx < SOKUDO_CELLS_X; ++cx) {
        uint16_t mn = 0xffff, mx = 0;
        // Interior voxel i is block index i + 1; the cell's voxels are 8c .. 8c + 7, plus one each side.
        for (int z = cz * 8 - 1; z <= cz * 8 + 8; ++z)
          for (int y = cy * 8 - 1; y <= cy * 8 + 8; ++y)
            for (int x = cx * 8 - 1; x <= cx * 8 + 8; ++x) {
              const uint16_t v = block[size_t(x + 1) + size_t(X) * (size_t(y + 1) + size_t(Y) * size_t(z + 1))];
              mn = std::min(mn, v), mx = std::max(mx, v);
            }
        const uint32_t got = cells[size_t(cx + SOKUDO_CELLS_X * (cy + SOKUDO_CELLS_Y * cz))];
        EXPECT_EQ(got & 0xffffu, mn) << cx << "," << cy << "," << cz;
        EXPECT_EQ(got >> 16, mx) << cx << "," << cy << "," << cz;
        all_mn = std::min(all_mn, mn), all_mx = std::max(all_mx, mx);
      }
  // The brick's own range closes the record: every voxel of the block but the apron's corners
  // beyond any cell's reach (there are none: the cells tile the interior and reach one voxel out).
  EXPECT_EQ(cells.back() & 0xffffu, all_mn);
  EXPECT_EQ(cells.back() >> 16, all_mx);
}

TEST(BrickCells, AVoxelJustOutsideACellWidensItsRangeButNotItsNeighboursBeyondReach) {
  std::vector<uint16_t> block(size_t(X) * Y * Z, 500);
  // Interior voxel (8, 8, 8): the first voxel of cell (1, 1, 1), the voxel after cell (0, 0, 0),
  // and two voxels away from cell (2, 2, 2)'s first voxel (16): outside its reach.
  block[size_t(9) + size_t(X) * (9 + size_t(Y) * 9)] = 9000;
  const auto cells = brick_cell_ranges(block.data());
  auto max_of = [&](int cx, int cy, int cz) {
    return cells[size_t(cx + SOKUDO_CELLS_X * (cy + SOKUDO_CELLS_Y * cz))] >> 16;
  };
  EXPECT_EQ(max_of(1, 1, 1), 9000u);
  EXPECT_EQ(max_of(0, 0, 0), 9000u);
  EXPECT_EQ(max_of(0, 1, 1), 9000u);
  EXPECT_EQ(max_of(2, 1, 1), 500u);
  EXPECT_EQ(max_of(2, 2, 2), 500u);
}

// The LUT read as the shader reads it: coordinate (clamp(w) * 255 + 0.5) / 256, linear filter.
float filtered_alpha(const TransferFunction& tf, double w) {
  const double u = std::clamp(w, 0.0, 1.0) * 255.0;
  const int i = int(std::floor(u));
  const double f = u - i;
  const float a0 = tf.rgba[size_t(std::min(i, 255))][3], a1 = tf.rgba[size_t(std::min(i + 1, 255))][3];
  return float(a0 * (1 - f) + a1 * f);
}

TEST(TransferClearEnds, PositionsPastTheEndsReadZeroAlphaAndTheEndsAreTight) {
  for (const auto& name : transfer_presets()) {
    auto tf = transfer_preset(name);
    ASSERT_TRUE(tf.is_ok());
    const auto c = tf->clear_ends();
    for (double w = -0.5; w <= 1.5; w += 1.0 / 4096) {
      if (w <= c.below || w >= c.above) {
        EXPECT_EQ(filtered_alpha(*tf, w), 0.0f) << name << " w=" << w;
      }
    }
    // Tight within one LUT entry: just inside either end something is opaque.
    if (c.below > -1e29) {
      EXPECT_GT(filtered_alpha(*tf, c.below + 2.0 / 255), 0.0f) << name;
    }
    if (c.above < 1e29) {
      EXPECT_GT(filtered_alpha(*tf, c.above - 2.0 / 255), 0.0f) << name;
    }
  }
  TransferFunction clear;  // all zero: transparent everywhere
  const auto c = clear.clear_ends();
  EXPECT_GE(c.below, 1.0);
  EXPECT_LE(c.above, 0.0);
}

TEST(TransferClearEnds, BonePresetIsClearBelowItsThreshold) {
  auto tf = transfer_preset("bone");
  ASSERT_TRUE(tf.is_ok());
  const auto c = tf->clear_ends();
  EXPECT_NEAR(c.below, 0.3, 2.0 / 255);
  EXPECT_GT(c.above, 1e29);
}

}  // namespace
}  // namespace sokudo
