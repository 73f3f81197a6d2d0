// LodSchedule: the serial completion order equals what LodCascade emits, every layer is completed
// exactly once, and a split only ever sends halves to higher parts.
#include <gtest/gtest.h>

#include <set>

#include "tools/lod_pyramid.h"
#include "tools/lod_schedule.h"

using namespace sokudo;

namespace {

// The order LodCascade (tools/lod_pyramid.h) completes layers in, for a tiny x/y extent.
std::vector<LayerId> cascade_order(uint64_t dz, uint32_t levels) {
  const uint64_t dims[3] = {2, 2, dz};
  std::vector<LayerId> out;
  LodCascade c(DType::kU8, sok::LodFilter::kMean, dims, levels,
               [&](uint32_t level, uint64_t z0, uint32_t, const void*) {
                 out.push_back({level, z0 / sok::kBrickZ});
               });
  std::vector<unsigned char> layer(2 * 2 * sok::kBrickZ, 1);
  for (uint64_t z = 0; z < dz; z += sok::kBrickZ) {
    out.push_back({0, z / sok::kBrickZ});
    c.push(0, z, uint32_t(std::min<uint64_t>(sok::kBrickZ, dz - z)), layer.data());
  }
  return out;
}

}  // namespace

TEST(LodSchedule, OrderMatchesTheSerialCascade) {
  for (uint64_t dz : {1ull, 31ull, 32ull, 33ull, 64ull, 65ull, 300ull, 1000ull, 1025ull, 4097ull}) {
    const uint64_t dims[3] = {2, 2, dz};
    for (uint32_t levels = 1; levels <= level_count(dims); ++levels) {
      LodSchedule s(dims, levels, 1);
      EXPECT_EQ(s.order(), cascade_order(dz, levels)) << "dz " << dz << " levels " << levels;
    }
  }
}

TEST(LodSchedule, EveryLayerOnceAndHalvesOnlyTravelUp) {
  const uint64_t dims[3] = {70, 40, 3000};
  for (uint32_t parts : {1u, 2u, 3u, 7u, 64u, 200u}) {
    LodSchedule s(dims, level_count(dims), parts);
    std::set<std::pair<uint32_t, uint64_t>> seen;
    for (const auto& id : s.order()) EXPECT_TRUE(seen.insert({id.level, id.layer}).second);
    uint64_t total = 0;
    for (uint32_t k = 0; k < s.levels(); ++k) total += s.layers(k);
    EXPECT_EQ(seen.size(), total);
    EXPECT_EQ(s.first_layer(0), 0u);
    EXPECT_EQ(s.first_layer(parts), s.layers(0));
    for (uint32_t k = 1; k < s.levels(); ++k)
      for (uint64_t j = 0; j < s.layers(k); ++j) {
        const uint32_t n = s.child_count(k, j);
        EXPECT_EQ(s.owner(k - 1, 2 * j + n - 1), s.owner(k, j)) << "the last child shares its parent's part";
        EXPECT_LE(s.owner(k - 1, 2 * j), s.owner(k, j)) << "halves travel to higher parts only";
      }
  }
}
