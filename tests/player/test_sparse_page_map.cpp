// SparsePageMap: the sparse backend's bookkeeping, tested without a GPU.
#include <gtest/gtest.h>

#include <set>
#include <tuple>

#include "player/sparse_page_map.h"

using sokudo::SparseBind;
using sokudo::SparsePageMap;

namespace {
const uint32_t kBrick[3] = {64, 32, 32};
const uint32_t kR8[3] = {64, 32, 32};   // standard 3D block for 8-bit texels
const uint32_t kR16[3] = {32, 32, 32};  // standard 3D block for 16-bit texels
}  // namespace

TEST(SparsePageMap, MapsABrickToTheBlocksOfItsGranularity) {
  SparsePageMap r8(kR8, kBrick, 65536, 8, 4);
  EXPECT_EQ(r8.pages_per_brick(), 1u);
  SparsePageMap r16(kR16, kBrick, 65536, 8, 4);
  EXPECT_EQ(r16.pages_per_brick(), 2u);
  const uint32_t b[3] = {3, 1, 2};
  ASSERT_TRUE(r16.bind_brick(1, b));
  auto batch = r16.take_batch();
  ASSERT_EQ(batch.size(), 2u);
  std::set<std::tuple<uint32_t, uint32_t, uint32_t>> offs;
  for (const auto& s : batch) {
    EXPECT_TRUE(s.bind);
    EXPECT_EQ(s.level, 1u);
    EXPECT_EQ(s.extent[0], 32u);
    offs.insert({s.offset[0], s.offset[1], s.offset[2]});
  }
  EXPECT_TRUE(offs.count({192, 32, 64}));
  EXPECT_TRUE(offs.count({224, 32, 64}));
}

TEST(SparsePageMap, RejectsGranularityThatDoesNotDivideTheBrick) {
  const uint32_t odd[3] = {48, 32, 32};
  EXPECT_FALSE(SparsePageMap::granularity_divides(odd, kBrick));
  EXPECT_TRUE(SparsePageMap::granularity_divides(kR16, kBrick));
}

TEST(SparsePageMap, PoolsPagesInsteadOfOneAllocationPerPage) {
  SparsePageMap m(kR8, kBrick, 65536, 16, 2);
  EXPECT_EQ(m.max_bricks(), 32u);
  for (uint32_t i = 0; i < 17; ++i) {
    const uint32_t b[3] = {i, 0, 0};
    ASSERT_TRUE(m.bind_brick(0, b));
  }
  EXPECT_EQ(m.pool_count(), 2u);  // 17 pages from two 16-page pools
  auto batch = m.take_batch();
  ASSERT_EQ(batch.size(), 17u);
  std::set<std::pair<uint32_t, uint64_t>> mem;
  for (const auto& s : batch) {
    EXPECT_LT(s.pool, 2u);
    EXPECT_EQ(s.pool_offset % 65536, 0u);
    EXPECT_LT(s.pool_offset, 16u * 65536);
    mem.insert({s.pool, s.pool_offset});
  }
  EXPECT_EQ(mem.size(), 17u);  // no page handed out twice
}

TEST(SparsePageMap, RefusesBindsBeyondThePoolLimit) {
  SparsePageMap m(kR16, kBrick, 65536, 4, 1);  // 4 pages = 2 bricks
  const uint32_t a[3] = {0, 0, 0}, b[3] = {1, 0, 0}, c[3] = {2, 0, 0};
  EXPECT_TRUE(m.bind_brick(0, a));
  EXPECT_TRUE(m.bind_brick(0, b));
  EXPECT_FALSE(m.bind_brick(0, c));
  m.unbind_brick(0, a);  // eviction returns the pages
  EXPECT_TRUE(m.bind_brick(0, c));
  EXPECT_EQ(m.pages_in_use(), 4u);
}

TEST(SparsePageMap, BatchFoldsUnbindThenRebindOfTheSameBlock) {
  SparsePageMap m(kR8, kBrick, 65536, 4, 1);
  const uint32_t a[3] = {0, 0, 0}, b[3] = {1, 0, 0};
  ASSERT_TRUE(m.bind_brick(0, a));
  ASSERT_TRUE(m.bind_brick(0, b));
  (void)m.take_batch();
  m.unbind_brick(0, a);
  ASSERT_TRUE(m.bind_brick(0, a));  // same block bound again in the same frame
  m.unbind_brick(0, b);
  auto batch = m.take_batch();
  ASSERT_EQ(batch.size(), 2u);  // one op per block: a bound, b unbound
  int binds = 0, unbinds = 0;
  for (const auto& s : batch) (s.bind ? binds : unbinds)++;
  EXPECT_EQ(binds, 1);
  EXPECT_EQ(unbinds, 1);
  EXPECT_TRUE(m.take_batch().empty());
}

TEST(SparsePageMap, EvictionUnbindsEveryPageOfTheBrick) {
  SparsePageMap m(kR16, kBrick, 65536, 8, 1);
  const uint32_t a[3] = {2, 2, 2};
  ASSERT_TRUE(m.bind_brick(3, a));
  EXPECT_TRUE(m.is_bound(3, a));
  (void)m.take_batch();
  m.unbind_brick(3, a);
  EXPECT_FALSE(m.is_bound(3, a));
  auto batch = m.take_batch();
  ASSERT_EQ(batch.size(), 2u);
  for (const auto& s : batch) EXPECT_FALSE(s.bind);
  EXPECT_EQ(m.pages_in_use(), 0u);
}
