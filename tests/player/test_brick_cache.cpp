// BrickCache: slot bookkeeping and least-recently-seen eviction shared by both backends.
#include <gtest/gtest.h>

#include "player/brick_cache.h"

using sokudo::BrickCache;
using sokudo::BrickKey;

TEST(BrickCache, FillsFreeSlotsThenEvictsTheLeastRecentlySeen) {
  BrickCache c(3);
  for (uint64_t i = 0; i < 3; ++i) ASSERT_TRUE(c.allocate({0, 0, i}, 10 + i, 100));
  c.touch(*c.find({0, 0, 0}), 20);  // brick 0 seen again: brick 1 is now the oldest
  auto a = c.allocate({0, 0, 9}, 21, 21);
  ASSERT_TRUE(a);
  ASSERT_TRUE(a->evicted);
  EXPECT_EQ(a->evicted->index, 1u);
  EXPECT_FALSE(c.find({0, 0, 1}));
  EXPECT_EQ(c.resident(), 3u);
}

TEST(BrickCache, NeverEvictsBricksSeenThisFrame) {
  BrickCache c(2);
  ASSERT_TRUE(c.allocate({0, 0, 1}, 5, 5));
  ASSERT_TRUE(c.allocate({0, 0, 2}, 5, 5));
  EXPECT_FALSE(c.allocate({0, 0, 3}, 5, 5));
  EXPECT_TRUE(c.allocate({0, 0, 3}, 6, 6));
}

TEST(BrickCache, EvictsBricksUnseenForNFrames) {
  BrickCache c(4);
  ASSERT_TRUE(c.allocate({0, 0, 1}, 1, 1));
  ASSERT_TRUE(c.allocate({0, 1, 1}, 8, 8));
  auto gone = c.evict_unseen(10, 5);
  ASSERT_EQ(gone.size(), 1u);
  EXPECT_EQ(gone[0].second.level, 0u);
  EXPECT_EQ(c.resident(), 1u);
}
