// Payloads shared across time steps: a stored brick whose payload equals the same brick's payload
// in the previous time step (same size, codec and checksum, then the same bytes) is not written
// again; its directory entry points at the earlier payload (formats/archive/archive_format.md,
// "Shared payloads"). Both converters decide it in their sinks, in directory order, from the
// bytes alone, so the layout stays the same for any thread or process count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/status.h"

namespace sokudo {

// Reads `size` bytes of a payload written earlier at `offset`.
using ReadPayload = std::function<Status(uint64_t offset, void* dst, size_t size)>;

// Whether the stored brick `entry` with payload bytes `payload` repeats the stored brick `prev`,
// whose payload lies at `prev_at` (read through `read`).
Result<bool> repeats_payload(const sok::BrickEntry& prev, uint64_t prev_at, const sok::BrickEntry& entry,
                             const std::vector<unsigned char>& payload, const ReadPayload& read);

struct SharedPayloads {
  uint64_t bricks = 0, bytes = 0;
};
// The stored bricks of time steps t > 0 whose entry points at the payload of the same brick in
// step t - 1, and the payload bytes that saved; `directory(t, level)` gives each brick directory
// (a BrickDirectory or a DirectoryBuilder: stored bricks are always listed).
template <typename DirectoryOf>
SharedPayloads count_shared(uint32_t timesteps, uint32_t levels, const DirectoryOf& directory) {
  SharedPayloads s;
  for (uint32_t t = 1; t < timesteps; ++t)
    for (uint32_t l = 0; l < levels; ++l) {
      const auto& now = directory(t, l);
      const auto& before = directory(t - 1, l);
      now.for_each_listed([&](uint64_t i, const sok::BrickEntry& e) {
        if (e.state != uint8_t(sok::BrickState::kStored) || i >= before.size()) return;
        const sok::BrickEntry b = before[i];
        if (b.state == uint8_t(sok::BrickState::kStored) && b.offset == e.offset) {
          ++s.bricks;
          s.bytes += e.stored_size;
        }
      });
    }
  return s;
}

}  // namespace sokudo
