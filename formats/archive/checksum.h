// Checksums of headers, tables and payloads: XXH3-64 (Debian's libxxhash).
#pragma once

#include <cstddef>
#include <cstdint>

namespace sokudo {
uint64_t checksum64(const void* data, size_t size);
}  // namespace sokudo
