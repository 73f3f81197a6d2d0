// brick_cell_ranges (player/brick_cells.cpp) against a brute force over the slot block, cell_runs
// against a brute force over the cells (a run may only cover clear cells, and should cover all it
// can), and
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
  EXPECT_EQ(cells[SOKUDO_CELLS_PER_BRICK] & 0xffffu, all_mn);
  EXPECT_EQ(cells[SOKUDO_CELLS_PER_BRICK] >> 16, all_mx);
  // Then the runs, empty until cell_runs() sets them for a transfer function.
  for (size_t i = SOKUDO_CELL_RUNS; i < cells.size(); ++i) EXPECT_EQ(cells[i], 0u) << i;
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

TEST(BrickCells, RunsCoverOnlyClearCellsAndAsManyAsTheBoxCanHold) {
  constexpr int CX = SOKUDO_CELLS_X, CY = SOKUDO_CELLS_Y, CZ = SOKUDO_CELLS_Z, N = SOKUDO_CELLS_PER_BRICK;
  CellClearRule rule;  // window = unorm / 65535: clear at or below 0.25, at or above 0.75
  rule.below = 0.25, rule.above = 0.75;
  auto at = [](int x, int y, int z) { return x + CX * (y + CY * z); };
  for (uint32_t seed : {1u, 2u, 3u, 4u}) {
    std::mt19937 rng(seed);
    std::vector<uint32_t> rec(SOKUDO_CELL_RECORD, 0);
    bool clear[N];
    for (int i = 0; i < N; ++i) {
      // Mostly clear (low or high ends), some spanning the middle; one exactly at the end value
      // counts as clear only past the margin, so it is not clear here.
      const int kind = int(rng() % (seed == 4 ? 2 : 5));
      const uint32_t lo = kind == 0   ? 100
                          : kind == 1 ? 60000
                                      : 20000,
                     hi = kind == 0   ? 9000
                          : kind == 1 ? 65535
                                      : 40000;
      rec[size_t(i)] = lo | hi << 16;
      clear[i] = kind < 2;
    }
    rec[5] = 0 | uint32_t(16383) << 16;  // max 0.249989: below the end by less than the margin: not clear
    clear[5] = false;
    cell_runs(rec.data(), rule);
    for (int z = 0; z < CZ; ++z)
      for (int y = 0; y < CY; ++y)
        for (int x = 0; x < CX; ++x)
          for (int o = 0; o < 8; ++o) {
            const int s[3] = {o & 1 ? -1 : 1, o & 2 ? -1 : 1, o & 4 ? -1 : 1};
            // Brute force: the largest cube from (x, y, z) towards the octant, inside the brick,
            // all of whose cells are clear.
            int want = -1;
            for (int k = 0; k < 8; ++k) {
              bool all = true;
              for (int c = 0; c <= k && all; ++c)
                for (int b = 0; b <= k && all; ++b)
                  for (int a = 0; a <= k && all; ++a) {
                    const int X2 = x + s[0] * a, Y2 = y + s[1] * b, Z2 = z + s[2] * c;
                    all = X2 >= 0 && Y2 >= 0 && Z2 >= 0 && X2 < CX && Y2 < CY && Z2 < CZ && clear[at(X2, Y2, Z2)];
                  }
              if (!all) break;
              want = k;
            }
            const uint32_t got = (rec[SOKUDO_CELL_RUNS + size_t(at(x, y, z))] >> (3 * o)) & 7u;
            EXPECT_EQ(got, uint32_t(std::max(want, 0)))
                << seed << " cell " << x << "," << y << "," << z << " octant " << o;
          }
    // The ranges themselves are left as they were.
    EXPECT_EQ(rec[5], uint32_t(16383) << 16);
  }
}

// What the shader computes for a range end (raymarch.comp.glsl window_of, in float), with and
// without a fused multiply-add.
bool shader_clear(uint32_t v, const CellClearRule& r, bool fma) {
  const float unorm = float(v) / 65535.0f, sc = float(r.scale), of = float(r.offset);
  const float w = fma ? std::fma(unorm, sc, of) : unorm * sc + of;
  return w <= float(r.below) || w >= float(r.above);
}

TEST(BrickCells, ClearOnTheCpuIsClearForTheShaderEvenForNarrowWindows) {
  // Windows from the whole range to 1/2000 of it, placed anywhere: a value the CPU calls clear
  // must be clear in the shader's float arithmetic, or a run would leap a sample that shows.
  int near = 0;
  for (double width : {1.0, 0.1, 0.01, 1.0 / 2000})
    for (double lo : {0.0, 0.3, 0.9 - width}) {
      CellClearRule r;
      r.scale = 1 / width, r.offset = -lo / width;
      // Ends whose float rounds towards the clear side (0.7 down, 0.8 up): the harder case.
      r.below = 0.7, r.above = 0.8;
      for (uint32_t v = 0; v < 65536; ++v) {
        if (!cell_range_clear(v | v << 16, r)) continue;
        ASSERT_TRUE(shader_clear(v, r, false) && shader_clear(v, r, true)) << width << " " << lo << " " << v;
        const double w = double(v) / 65535.0 * r.scale + r.offset;
        near += std::abs(w - r.below) < 0.01 || std::abs(w - r.above) < 0.01;
      }
    }
  EXPECT_GT(near, 100);  // the check reached values next to the ends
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
