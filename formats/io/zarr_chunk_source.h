// The stored chunks of one Zarr array in a directory store: the bytes of the chunk at given
// grid coordinates, read from its own file or, when the array is sharded, from its shard
// through the shard's index (each index read once and kept, a bounded number of them). Safe to
// call from several threads. A chunk whose key (or shard, or index entry) is absent is
// "missing": it reads as the fill value, as the Zarr specification says.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "formats/io/zarr_array.h"
#include "formats/io/zarr_shard.h"

namespace sokudo {

class ZarrChunkSource {
 public:
  ZarrChunkSource(std::string array_dir, ZarrArrayMeta meta) : dir_(std::move(array_dir)), m_(std::move(meta)) {}

  // Reads the stored bytes of chunk `coords` into out; false in *present when missing.
  Status read(const std::vector<uint64_t>& coords, std::vector<unsigned char>& out, bool* present);
  // "array <dir> chunk <key>" (sharded: "... shard <key> inner chunk (z,y,x)") for messages.
  std::string where(const std::vector<uint64_t>& coords) const;
  const ZarrArrayMeta& meta() const { return m_; }
  uint64_t bytes_read() const { return bytes_; }

 private:
  using Index = std::shared_ptr<const std::vector<ZarrShardEntry>>;
  uint64_t max_stored_bytes() const;  // a chunk's largest encoding: bigger files are damage
  Status check_stored_size(uint64_t n, const std::vector<uint64_t>& coords) const;
  Result<Index> shard_index(const std::vector<uint64_t>& shard, const std::string& path);

  std::string dir_;
  ZarrArrayMeta m_;
  std::atomic<uint64_t> bytes_{0};
  std::mutex mu_;
  std::map<std::vector<uint64_t>, Index> indexes_;  // null Index: the shard file is absent
};

}  // namespace sokudo
