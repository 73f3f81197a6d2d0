#include "player/budget_plan.h"

#include <algorithm>

namespace sokudo {

BudgetSplit split_budget(uint64_t budget, uint64_t readback, const std::vector<LayerDemand>& layers) {
  BudgetSplit s;
  s.fixed = readback;
  for (const LayerDemand& d : layers) s.fixed += d.fixed + d.min_store;
  if (budget <= s.fixed) {
    s.error = "--budget " + std::to_string(budget >> 20) + " MiB is too small: the images and tables alone take " +
              std::to_string((s.fixed + (1 << 20) - 1) >> 20) + " MiB";
    return s;
  }
  const uint64_t spare = budget - s.fixed;
  const uint64_t share = layers.empty() ? 0 : spare / layers.size();
  // Capped layers first: each takes what it can use of an equal share.
  uint64_t left = spare;
  size_t uncapped = 0;
  s.store.resize(layers.size());
  for (size_t i = 0; i < layers.size(); ++i) {
    const LayerDemand& d = layers[i];
    if (d.max_store == UINT64_MAX) {
      ++uncapped;
      continue;
    }
    const uint64_t extra = std::min(d.max_store - std::min(d.max_store, d.min_store), share);
    s.store[i] = d.min_store + extra;
    left -= extra;
  }
  // The layers without a cap share everything else (the last takes the rounding).
  const uint64_t each = uncapped ? left / uncapped : 0;
  for (size_t i = 0, seen = 0; i < layers.size(); ++i) {
    if (layers[i].max_store != UINT64_MAX) continue;
    const uint64_t extra = ++seen == uncapped ? left : each;
    s.store[i] = layers[i].min_store + extra;
    left -= extra;
  }
  return s;
}

LayerDemand volume_demand(uint64_t budget, uint64_t slot_bytes, uint64_t renderer_fixed, uint32_t* staging_slots) {
  const uint32_t staging = uint32_t(std::clamp<uint64_t>(budget / 16 / slot_bytes, 2, 32));
  if (staging_slots) *staging_slots = staging;
  LayerDemand d;
  d.fixed = renderer_fixed + staging * slot_bytes + 65536;  // + the feedback readback
  d.min_store = 4 * slot_bytes;                             // headroom for the store's own rounding
  return d;
}

LayerDemand mesh_demand(uint64_t page_slot, uint64_t renderer_fixed, uint64_t pages) {
  LayerDemand d;
  d.fixed = renderer_fixed;
  d.min_store = page_slot;
  d.max_store = page_slot + page_slot * pages;
  return d;
}

BudgetPlan plan_budget(const BudgetInputs& in) {
  BudgetPlan p;
  std::vector<LayerDemand> layers;
  if (in.page_slot) layers.push_back(mesh_demand(in.page_slot, in.mesh_fixed, in.mesh_pages));
  if (in.volume_slot) layers.push_back(volume_demand(in.budget, in.volume_slot, in.volume_fixed, &p.staging_slots));
  const BudgetSplit s = split_budget(in.budget, in.readback, layers);
  p.fixed = s.fixed;
  p.error = s.error;
  if (!s.error.empty()) return p;
  if (in.page_slot) p.pool_bytes = s.store.front();
  if (in.volume_slot) p.store_bytes = s.store.back();
  return p;
}

}  // namespace sokudo
