// Positional writes that finish or fail: the one pwrite loop of the tree (the archive writer and
// the split converter's spool and copies use it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "formats/archive/status.h"

namespace sokudo {

// Writes all `size` bytes of `data` at `offset` of `fd`, retrying on EINTR and short writes.
// Errors are kIo naming `path`, the offset and the cause:
//   "<path>: write failed at offset N<context>: <strerror>", or "...: write returned 0 bytes".
// context (e.g. " (destination x.sok)") is appended after the offset.
Status pwrite_all(int fd, const void* data, size_t size, uint64_t offset, const std::string& path,
                  const std::string& context = "");

}  // namespace sokudo
