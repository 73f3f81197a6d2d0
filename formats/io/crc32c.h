// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78, initial and final XOR 0xFFFFFFFF): the
// checksum of Zarr v3's `crc32c` codec, which guards every shard index sokudo writes or reads.
#pragma once

#include <cstddef>
#include <cstdint>

namespace sokudo {

// The CRC-32C of n bytes ("123456789" -> 0xE3069283).
uint32_t crc32c(const void* data, size_t n);

}  // namespace sokudo
