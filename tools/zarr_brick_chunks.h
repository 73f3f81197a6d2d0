// One brick as one Zarr chunk (`bytes` little-endian + `zstd`): an empty brick, or a constant
// one equal to the fill value, is a missing chunk; a zstd payload of the export's type is
// copied as it is (its checksum checked here with `verify`, else left to the caller: the export
// checks it as it copies); anything else (raw payloads, other constant bricks, f16 widened to
// f32) is zstd-encoded here.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "formats/archive/brick_codec.h"
#include "tools/zarr_export_plan.h"

namespace sokudo {

enum class ChunkKind { kMissing, kCopied, kEncoded };

struct ChunkBytes {
  ChunkKind kind = ChunkKind::kMissing;
  const unsigned char* data = nullptr;  // kCopied: inside the archive's mapping
  size_t arena_offset = 0;              // kEncoded: inside the caller's arena
  size_t size = 0;
  uint64_t checksum = 0;  // kCopied: the payload's checksum64 from the brick directory
};

// One per thread.
class BrickChunker {
 public:
  BrickChunker(const VolumeView& v, const ZarrExportPlan& plan, int zstd_level, bool verify);
  // The chunk of brick `index` of (t, level). Encoded bytes are appended to `arena`.
  Result<ChunkBytes> chunk(uint32_t t, uint32_t level, uint64_t index, std::vector<unsigned char>& arena);

 private:
  Result<ChunkBytes> encode_brick(uint32_t t, uint32_t level, uint64_t index, std::vector<unsigned char>& arena);

  const VolumeView& v_;
  const ZarrExportPlan& plan_;
  bool verify_;
  BrickEncoder encoder_;
  std::vector<unsigned char> brick_, wide_, out_;
};

}  // namespace sokudo
