#include "formats/archive/checksum.h"

#include <xxhash.h>

namespace sokudo {
uint64_t checksum64(const void* data, size_t size) { return XXH3_64bits(data, size); }
}  // namespace sokudo
