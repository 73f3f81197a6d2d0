// Writing one export file (a Zarr shard or chunk) from pieces: bytes in memory (encoded chunks,
// the shard index) and ranges of the archive (brick payloads copied as they are). Archive
// ranges go through copy_file_range, the in-kernel copy cp uses, merged into one call where
// consecutive pieces are consecutive in both files; where the file system refuses, the bytes are
// written from the archive's mapping instead.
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
};

// Creates path (and its parent directories) holding the pieces; gaps between pieces read as
// zeros. All of it or an error naming the path.
Status write_pieces(const std::string& path, const std::vector<FilePiece>& pieces, int archive_fd);

}  // namespace sokudo
