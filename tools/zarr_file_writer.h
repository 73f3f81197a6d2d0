// Writing one export file (a Zarr shard or chunk) from pieces: bytes in memory (encoded chunks,
// the shard index) and ranges of the archive (brick payloads copied as they are). Archive
// ranges laid out alike in both files are merged into one copy. Unchecked, a copy is
// copy_file_range, the in-kernel copy cp uses; checked, the archive bytes are read into a small
// buffer, each payload's checksum is checked there, and the buffer is written: on 2 cores that
// is as fast as the kernel copy, where hashing the archive's mapping first costs the time of a
// second pass over memory and the page faults of the mapping.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

struct FilePiece {
  const unsigned char* data = nullptr;  // the bytes (for archive ranges: inside the mapping)
  size_t size = 0;
  uint64_t at = 0;              // offset in the output file
  int64_t archive_offset = -1;  // >= 0: the same bytes at this offset of archive_fd
  uint64_t checksum = 0;        // archive ranges: the checksum64 their bytes must have
};

// Creates path (and its parent directories) holding the pieces; gaps between pieces read as
// zeros. All of it or an error naming the path; with `check`, an archive range whose bytes do
// not match its checksum is a kChecksum error naming the path and the archive offset.
Status write_pieces(const std::string& path, const std::vector<FilePiece>& pieces, int archive_fd, bool check = false);

}  // namespace sokudo
