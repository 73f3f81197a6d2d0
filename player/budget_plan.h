// The GPU budget split, as a pure function (no Vulkan), so it is unit tested without a device:
// everything of fixed size first (render targets, tables, readback, staging), then the brick
// store and the mesh page pool share what remains: half each in a mixed scene, the pool never
// more than the whole mesh (what the mesh cannot use goes to the store).
#pragma once

#include <cstdint>
#include <string>

namespace sokudo {

struct BudgetInputs {
  uint64_t budget = 0;  // bytes (--budget)
  uint64_t readback = 0;  // image readback buffer
  // Volume (volume_slot == 0: no volume): bytes of one brick slot and of the renderer's fixed
  // resources (tables, targets, feedback).
  uint64_t volume_slot = 0, volume_fixed = 0;
  // Mesh (page_slot == 0: no mesh): bytes of one page slot, of the renderer's fixed resources,
  // and the page count.
  uint64_t page_slot = 0, mesh_fixed = 0, mesh_pages = 0;
};

struct BudgetPlan {
  uint64_t fixed = 0;          // everything of fixed size, staging and one page slot included
  uint32_t staging_slots = 0;  // bricks uploaded per frame (budget / 16, 2..32)
  uint64_t store_bytes = 0;    // brick store (residency) bytes
  uint64_t pool_bytes = 0;     // mesh page pool bytes (at least one page slot when there is a mesh)
  std::string error;           // non-empty: the budget cannot hold the fixed part (says how much it needs)
};

BudgetPlan plan_budget(const BudgetInputs& in);

}  // namespace sokudo
