// Private to formats/: a walk over an OpenVDB file's bytes that refuses what libopenvdb would
// allocate by without the file holding the bytes behind it (formats/io/vdb_file_check.cpp has the
// layout it follows and the rule).
#pragma once

#include <cstdint>
#include <string>

#include "formats/archive/status.h"

namespace sokudo {

// Walks the header, file metadata and grid descriptors of `path` (`file_size` bytes), and for
// every float and double grid its metadata, transform, tree topology and leaf buffers. Returns
// kFormat naming the file, the grid and the cause for a length, offset, count or mask that the
// file's bytes cannot back; kIo when the file cannot be read. Every file libopenvdb 10 writes
// passes. Layouts it does not walk (file versions before 222 or after 224, no grid offsets)
// are kUnsupported.
Status check_vdb_file(const std::string& path, uint64_t file_size);

}  // namespace sokudo
