#include "tools/payload_sharing.h"

#include <cstring>

namespace sokudo {

namespace {

bool stored(const sok::BrickEntry& e) { return e.state == uint8_t(sok::BrickState::kStored); }

}  // namespace

Result<bool> repeats_payload(const sok::BrickEntry& prev, uint64_t prev_at, const sok::BrickEntry& entry,
                             const std::vector<unsigned char>& payload, const ReadPayload& read) {
  if (!sok::same_payload_description(prev, entry) || payload.size() != entry.stored_size) return false;
  thread_local std::vector<unsigned char> earlier;
  earlier.resize(payload.size());
  SOKUDO_TRY(read(prev_at, earlier.data(), earlier.size()));
  return std::memcmp(earlier.data(), payload.data(), payload.size()) == 0;
}

SharedPayloads count_shared(uint32_t timesteps, uint32_t levels, const DirectoryOf& directory) {
  SharedPayloads s;
  for (uint32_t t = 1; t < timesteps; ++t)
    for (uint32_t l = 0; l < levels; ++l) {
      const auto now = directory(t, l), before = directory(t - 1, l);
      for (size_t i = 0; i < now.size() && i < before.size(); ++i) {
        if (stored(now[i]) && stored(before[i]) && now[i].offset == before[i].offset) {
          ++s.bricks;
          s.bytes += now[i].stored_size;
        }
      }
    }
  return s;
}

}  // namespace sokudo
