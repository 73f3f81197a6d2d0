// The shard index of Zarr v3's `sharding_indexed` codec, as sokudo writes and reads it: one
// (offset, nbytes) pair of little-endian u64 per inner chunk, inner chunks in C order over the
// shard's chunk grid, followed by the CRC-32C of those bytes (index_codecs [bytes, crc32c],
// index_location "end"). A chunk that is absent (reads as the fill value) has both fields
// 2^64 - 1. Offsets are from the start of the shard file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

inline constexpr uint64_t kZarrMissingChunk = ~uint64_t(0);

struct ZarrShardEntry {
  uint64_t offset = kZarrMissingChunk;
  uint64_t nbytes = kZarrMissingChunk;
  bool missing() const { return offset == kZarrMissingChunk && nbytes == kZarrMissingChunk; }
};

// Bytes of the encoded index of a shard of `chunks` inner chunks: 16 per chunk + 4 (CRC-32C).
inline size_t zarr_shard_index_bytes(size_t chunks, bool with_crc = true) { return 16 * chunks + (with_crc ? 4 : 0); }

// Writes the index of entries (in C order) to out, which holds zarr_shard_index_bytes(n) bytes.
void encode_zarr_shard_index(std::span<const ZarrShardEntry> entries, unsigned char* out);

// Reads the index of a shard of shard_size bytes (`index` is its last -- or, with at_start,
// first -- zarr_shard_index_bytes(chunks, with_crc) bytes): the checksum must match and every
// present chunk lie inside the data part of the shard. `what` names the shard in errors
// (kFormat: an input is damaged, exit 2).
Result<std::vector<ZarrShardEntry>> decode_zarr_shard_index(std::span<const unsigned char> index, size_t chunks,
                                                            uint64_t shard_size, const std::string& what,
                                                            bool with_crc = true, bool at_start = false);

}  // namespace sokudo
