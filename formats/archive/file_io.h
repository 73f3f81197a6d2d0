// Positional reads, writes and copies that finish or fail: the one pread, pwrite and
// copy_file_range loop of the tree (the archive writer, the readers of raw files and Zarr chunks,
// the split converter's spool and the OME-Zarr export use them).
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

// Reads all `size` bytes at `offset` of `fd` into `dst`, retrying on EINTR and short reads.
// A read error is kIo, "<path>: read failed at offset N: <strerror>"; a file that ends first is
// kFormat, "<path>: file ends at offset N (truncated?)". `path` names what is read (a file, or
// "array a chunk k" for a Zarr chunk).
Status pread_all(int fd, void* dst, size_t size, uint64_t offset, const std::string& path);

// Copies `size` bytes at `from` of `in` to `to` of `out`: in the kernel (copy_file_range, which
// shares extents where the file system can) and, where the kernel refuses, through a buffer.
// Errors name `path` (the destination).
Status copy_range(int in, uint64_t from, int out, uint64_t to, uint64_t size, const std::string& path);

}  // namespace sokudo
