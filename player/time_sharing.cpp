#include "player/time_sharing.h"

namespace sokudo {

namespace {

bool same_entry(const sok::BrickEntry& a, const sok::BrickEntry& b) {
  if (a.state != b.state) return false;
  if (a.state == uint8_t(sok::BrickState::kConstant)) return a.constant_bits == b.constant_bits;
  if (a.state == uint8_t(sok::BrickState::kStored)) return a.offset == b.offset && sok::same_payload_description(a, b);
  return true;  // empty: every empty brick reads back as the volume's one fill value
}

}  // namespace

bool TimeSharing::same_as_before(const BrickTable& layout, uint32_t t, uint32_t entry) {
  const BrickKey k = layout.key(entry);
  const auto now = v_.bricks(t, k.level), before = v_.bricks(t - 1, k.level);
  const uint32_t first = layout.levels()[k.level].first;
  if (!same_entry(now[k.index], before[k.index])) return false;
  layout.neighbours(entry, around_);
  for (uint32_t n : around_)
    if (!same_entry(now[n - first], before[n - first])) return false;
  return true;
}

uint32_t TimeSharing::source(const BrickTable& layout, uint32_t t, uint32_t entry) {
  while (source_.size() <= t) {
    const uint32_t s = uint32_t(source_.size());
    std::vector<uint32_t> from(layout.entries(), s);
    if (s > 0)
      for (uint32_t e = 0; e < layout.entries(); ++e)
        if (same_as_before(layout, s, e)) from[e] = source_[s - 1][e];
    source_.push_back(std::move(from));
  }
  return source_[t][entry];
}

}  // namespace sokudo
