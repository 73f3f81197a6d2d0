#include "formats/io/zarr_shard.h"

#include <cstring>

#include "formats/io/crc32c.h"

namespace sokudo {

namespace {

void put_u64(unsigned char* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = (unsigned char)(v >> (8 * i));
}

uint64_t get_u64(const unsigned char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t(p[i]) << (8 * i);
  return v;
}

}  // namespace

void encode_zarr_shard_index(std::span<const ZarrShardEntry> entries, unsigned char* out) {
  for (size_t i = 0; i < entries.size(); ++i) {
    put_u64(out + 16 * i, entries[i].offset);
    put_u64(out + 16 * i + 8, entries[i].nbytes);
  }
  const uint32_t crc = crc32c(out, 16 * entries.size());
  for (int i = 0; i < 4; ++i) out[16 * entries.size() + i] = (unsigned char)(crc >> (8 * i));
}

Result<std::vector<ZarrShardEntry>> decode_zarr_shard_index(std::span<const unsigned char> tail, size_t chunks,
                                                            uint64_t shard_size, const std::string& what, bool with_crc,
                                                            bool at_start) {
  const size_t n = zarr_shard_index_bytes(chunks, with_crc);
  if (tail.size() != n || shard_size < n)
    return error(ErrorCode::kFormat, what + ": shard of " + std::to_string(shard_size) +
                                         " bytes is too small for its index of " + std::to_string(n) + " bytes");
  if (with_crc) {
    const uint32_t stored =
        uint32_t(tail[n - 4]) | uint32_t(tail[n - 3]) << 8 | uint32_t(tail[n - 2]) << 16 | uint32_t(tail[n - 1]) << 24;
    if (crc32c(tail.data(), n - 4) != stored)
      return error(ErrorCode::kFormat, what + ": shard index CRC-32C does not match (damaged shard)");
  }
  std::vector<ZarrShardEntry> out(chunks);
  const uint64_t data_begin = at_start ? n : 0, data_end = at_start ? shard_size : shard_size - n;
  for (size_t i = 0; i < chunks; ++i) {
    out[i] = {get_u64(tail.data() + 16 * i), get_u64(tail.data() + 16 * i + 8)};
    if (out[i].missing()) continue;
    if (out[i].offset < data_begin || out[i].offset > data_end || out[i].nbytes > data_end - out[i].offset)
      return error(ErrorCode::kFormat, what + ": inner chunk " + std::to_string(i) +
                                           " lies outside the shard (offset " + std::to_string(out[i].offset) + ", " +
                                           std::to_string(out[i].nbytes) + " bytes)");
  }
  return out;
}

}  // namespace sokudo
