#include "player/budget_plan.h"

#include <algorithm>

namespace sokudo {

BudgetPlan plan_budget(const BudgetInputs& in) {
  BudgetPlan p;
  p.fixed = in.readback;
  if (in.volume_slot) {
    p.staging_slots = uint32_t(std::clamp<uint64_t>(in.budget / 16 / in.volume_slot, 2, 32));
    // Staging, the feedback readback and four slots of headroom for the store's own rounding.
    p.fixed += in.volume_fixed + p.staging_slots * in.volume_slot + 65536 + 4 * in.volume_slot;
  }
  if (in.page_slot) p.fixed += in.mesh_fixed + in.page_slot;  // at least one page
  if (in.budget <= p.fixed) {
    p.error = "--budget " + std::to_string(in.budget >> 20) + " MiB is too small: the images and tables alone take " +
              std::to_string((p.fixed + (1 << 20) - 1) >> 20) + " MiB";
    return p;
  }
  const uint64_t spare = in.budget - p.fixed;
  if (in.page_slot) {
    const uint64_t whole_mesh = in.page_slot * in.mesh_pages;
    p.pool_bytes = in.page_slot + std::min<uint64_t>(whole_mesh, in.volume_slot ? spare / 2 : spare);
  }
  // The store's four headroom slots come back to it (they were held out of the spare above).
  const uint64_t pool_extra = p.pool_bytes > in.page_slot ? p.pool_bytes - in.page_slot : 0;
  if (in.volume_slot) p.store_bytes = spare - pool_extra + 4 * in.volume_slot;
  return p;
}

}  // namespace sokudo
