// The GPU budget split, as pure functions (no Vulkan), so they are unit tested without a device.
// split_budget: everything of fixed size first (the readback, each layer's fixed resources and
// the smallest store each can work with), then the layers share what remains equally; a layer
// that can use less than its share (a mesh smaller than its half) takes only what it can use and
// the rest goes to the layers without such a cap (a brick store can always use more).
// plan_budget: the same split written out for the one-volume + one-mesh scene (and what a volume
// layer asks: staging of budget / 16 bricks, 2..32, and four slots of store headroom).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sokudo {

// What a layer asks of the budget: fixed bytes besides its store, the smallest store it can work
// with, the most it can use (UINT64_MAX: all it is given).
struct LayerDemand {
  uint64_t fixed = 0, min_store = 0, max_store = UINT64_MAX;
  std::string refused;  // non-empty: the layer cannot draw this object at any budget (says why)
};

struct BudgetSplit {
  uint64_t fixed = 0;           // readback + every layer's fixed bytes and smallest store
  std::vector<uint64_t> store;  // per layer, in the order given: min_store + its share of the rest
  std::string error;            // non-empty: the budget cannot hold the fixed part (says how much it needs)
};

BudgetSplit split_budget(uint64_t budget, uint64_t readback, const std::vector<LayerDemand>& layers);

// A volume layer's demand: staging of budget / 16 bricks (2..32), the feedback readback, and a
// store of at least four slots. staging_slots receives the staging size.
LayerDemand volume_demand(uint64_t budget, uint64_t slot_bytes, uint64_t renderer_fixed, uint32_t* staging_slots);
// A mesh layer's demand: at least one page slot, at most the whole mesh.
LayerDemand mesh_demand(uint64_t page_slot, uint64_t renderer_fixed, uint64_t pages);

struct BudgetInputs {
  uint64_t budget = 0;    // bytes (--budget)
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
