// plan_budget (player/budget_plan.h), the GPU budget split, against figures worked out by hand.
#include <gtest/gtest.h>

#include "player/budget_plan.h"

using sokudo::BudgetInputs;
using sokudo::plan_budget;

namespace {
constexpr uint64_t MiB = 1 << 20;
constexpr uint64_t kSlot = 66 * 34 * 34 * 2;  // an atlas slot: 152,592 bytes
}  // namespace

TEST(BudgetPlan, VolumeOnlyGivesEverythingBeyondTheFixedPartToTheStore) {
  BudgetInputs in;
  in.budget = 64 * MiB, in.readback = 1 * MiB, in.volume_slot = kSlot, in.volume_fixed = 3 * MiB;
  const auto p = plan_budget(in);
  ASSERT_TRUE(p.error.empty()) << p.error;
  // 64 MiB / 16 / 152,592 = 27.48: 27 staging slots.
  EXPECT_EQ(p.staging_slots, 27u);
  const uint64_t fixed = 1 * MiB + 3 * MiB + 27 * kSlot + 65536 + 4 * kSlot;
  EXPECT_EQ(p.fixed, fixed);
  EXPECT_EQ(p.pool_bytes, 0u);
  // The four headroom slots go back to the store: store + fixed = budget + 4 slots of headroom.
  EXPECT_EQ(p.store_bytes, 64 * MiB - fixed + 4 * kSlot);
}

TEST(BudgetPlan, StagingStaysBetweenTwoAndThirtyTwoSlots) {
  BudgetInputs in;
  in.readback = 0, in.volume_slot = kSlot;
  in.budget = 4 * MiB;  // 4 MiB / 16 / slot = 1.7
  EXPECT_EQ(plan_budget(in).staging_slots, 2u);
  in.budget = 1024 * MiB;  // 440
  EXPECT_EQ(plan_budget(in).staging_slots, 32u);
}

TEST(BudgetPlan, MixedSceneSplitsWhatRemainsInHalvesAndThePoolNeverExceedsTheMesh) {
  BudgetInputs in;
  in.budget = 100 * MiB, in.readback = 0, in.volume_slot = kSlot, in.volume_fixed = 0;
  in.page_slot = 64 * 1024, in.mesh_fixed = 2 * MiB, in.mesh_pages = 10000;  // a 625 MiB mesh
  auto p = plan_budget(in);
  ASSERT_TRUE(p.error.empty()) << p.error;
  const uint64_t spare = 100 * MiB - p.fixed;
  EXPECT_EQ(p.pool_bytes, in.page_slot + spare / 2);
  EXPECT_EQ(p.store_bytes, spare - spare / 2 + 4 * kSlot);
  // A mesh of 8 pages: the pool takes the whole mesh, the store all the rest.
  in.mesh_pages = 8;
  p = plan_budget(in);
  EXPECT_EQ(p.pool_bytes, in.page_slot + 8 * in.page_slot);
  EXPECT_EQ(p.store_bytes, 100 * MiB - p.fixed - 8 * in.page_slot + 4 * kSlot);
}

TEST(BudgetPlan, MeshOnlyPoolTakesTheSpareUpToTheWholeMesh) {
  BudgetInputs in;
  in.budget = 16 * MiB, in.readback = MiB, in.page_slot = 64 * 1024, in.mesh_fixed = MiB, in.mesh_pages = 1000;
  auto p = plan_budget(in);
  ASSERT_TRUE(p.error.empty()) << p.error;
  EXPECT_EQ(p.fixed, 2 * MiB + 64 * 1024);
  EXPECT_EQ(p.pool_bytes, 64 * 1024 + (16 * MiB - p.fixed));
  EXPECT_EQ(p.store_bytes, 0u);
  EXPECT_EQ(p.staging_slots, 0u);
}

TEST(BudgetPlan, ABudgetBelowTheFixedPartIsAnErrorSayingWhatItNeeds) {
  BudgetInputs in;
  in.budget = 4 * MiB, in.readback = 3 * MiB, in.volume_slot = kSlot, in.volume_fixed = 2 * MiB;
  const auto p = plan_budget(in);
  // 3 + 2 MiB + 6 slots (2 staging + 4) + 64 KiB = 5.94 MiB: 6 MiB rounded up.
  EXPECT_EQ(p.error, "--budget 4 MiB is too small: the images and tables alone take 6 MiB");
}

// split_budget, the general rule the session applies to any set of layers.
using sokudo::LayerDemand;
using sokudo::split_budget;

TEST(BudgetSplit, ThreeLayersShareEquallyAndACappedLayerGivesWhatItCannotUseToTheOthers) {
  // Two volumes (no cap) and a mesh that can use at most 10 MiB beyond its one page.
  const LayerDemand mesh{2 * MiB, 64 * 1024, 64 * 1024 + 10 * MiB};
  const LayerDemand vol{3 * MiB, 4 * kSlot, UINT64_MAX};
  const uint64_t budget = 100 * MiB, readback = MiB;
  const auto s = split_budget(budget, readback, {mesh, vol, vol});
  ASSERT_TRUE(s.error.empty()) << s.error;
  const uint64_t fixed = MiB + (2 * MiB + 64 * 1024) + 2 * (3 * MiB + 4 * kSlot);
  EXPECT_EQ(s.fixed, fixed);
  const uint64_t spare = budget - fixed;  // 91.77 MiB: a third (30.6 MiB) is more than the mesh can use
  ASSERT_EQ(s.store.size(), 3u);
  EXPECT_EQ(s.store[0], 64 * 1024 + 10 * MiB);
  const uint64_t rest = spare - 10 * MiB;  // the volumes halve what the mesh left
  EXPECT_EQ(s.store[1], 4 * kSlot + rest / 2);
  EXPECT_EQ(s.store[2], 4 * kSlot + rest - rest / 2);
  // Nothing is handed out twice: fixed + every store's share of the spare = the budget.
  EXPECT_EQ(s.fixed + (s.store[0] - mesh.min_store) + (s.store[1] - vol.min_store) + (s.store[2] - vol.min_store),
            budget);
}

TEST(BudgetSplit, CappedLayersAloneLeaveWhatNoneCanUseUnspent) {
  const LayerDemand small{MiB, MiB, 3 * MiB};  // can use 2 MiB beyond its minimum
  const auto s = split_budget(64 * MiB, 0, {small, small});
  ASSERT_TRUE(s.error.empty()) << s.error;
  EXPECT_EQ(s.store[0], 3 * MiB);
  EXPECT_EQ(s.store[1], 3 * MiB);
}

TEST(BudgetSplit, ALayerWithinItsShareTakesItAllAndTheFixedPartIsCheckedFirst) {
  const LayerDemand capped{0, MiB, 50 * MiB};
  const LayerDemand open{0, MiB, UINT64_MAX};
  auto s = split_budget(10 * MiB, 0, {capped, open});
  ASSERT_TRUE(s.error.empty()) << s.error;
  EXPECT_EQ(s.store[0], MiB + 4 * MiB);  // half of the 8 MiB spare: below its cap
  EXPECT_EQ(s.store[1], MiB + 4 * MiB);
  s = split_budget(2 * MiB, 0, {capped, open});  // exactly the two minimum stores: nothing to split
  EXPECT_EQ(s.error, "--budget 2 MiB is too small: the images and tables alone take 2 MiB");
}
