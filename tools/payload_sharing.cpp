#include "tools/payload_sharing.h"

#include <cstring>

namespace sokudo {

Result<bool> repeats_payload(const sok::BrickEntry& prev, uint64_t prev_at, const sok::BrickEntry& entry,
                             const std::vector<unsigned char>& payload, const ReadPayload& read) {
  if (!sok::same_payload_description(prev, entry) || payload.size() != entry.stored_size) return false;
  thread_local std::vector<unsigned char> earlier;
  earlier.resize(payload.size());
  SOKUDO_TRY(read(prev_at, earlier.data(), earlier.size()));
  return std::memcmp(earlier.data(), payload.data(), payload.size()) == 0;
}

}  // namespace sokudo
