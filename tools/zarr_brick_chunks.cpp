#include "tools/zarr_brick_chunks.h"

#include <cstring>

#include "formats/archive/checksum.h"

namespace sokudo {

BrickChunker::BrickChunker(const VolumeView& v, const ZarrExportPlan& plan, int zstd_level, bool verify)
    : v_(v), plan_(plan), verify_(verify), encoder_(sok::Codec::kZstd, zstd_level), brick_(v.brick_bytes()) {}

Result<ChunkBytes> BrickChunker::chunk(uint32_t t, uint32_t level, uint64_t index, std::vector<unsigned char>& arena) {
  const auto& e = v_.bricks(t, level)[index];
  switch (sok::BrickState(e.state)) {
    case sok::BrickState::kEmpty:
      return ChunkBytes{};
    case sok::BrickState::kConstant:
      if (export_bits(plan_, e.constant_bits) == plan_.fill_bits) return ChunkBytes{};
      return encode_brick(t, level, index, arena);
    case sok::BrickState::kStored:
      break;
  }
  if (sok::Codec(e.codec) != sok::Codec::kZstd || plan_.widen_f16) return encode_brick(t, level, index, arena);
  const unsigned char* src = v_.archive().data() + e.offset;
  if (verify_ && checksum64(src, e.stored_size) != e.checksum)
    return error(ErrorCode::kChecksum,
                 v_.archive().where("time " + std::to_string(t) + " level " + std::to_string(level) + " brick " +
                                    std::to_string(index) + ": payload checksum mismatch (damaged archive)"));
  return ChunkBytes{ChunkKind::kCopied, src, 0, e.stored_size, e.checksum};
}

Result<ChunkBytes> BrickChunker::encode_brick(uint32_t t, uint32_t level, uint64_t index,
                                              std::vector<unsigned char>& arena) {
  if (auto s = v_.decode_brick(t, level, index, brick_.data()); !s) return s;
  const void* src = brick_.data();
  size_t n = brick_.size();
  if (plan_.widen_f16) {
    wide_.resize(sok::kBrickVoxels * sizeof(float));
    const auto* h = reinterpret_cast<const uint16_t*>(brick_.data());
    auto* f = reinterpret_cast<float*>(wide_.data());
    for (uint64_t i = 0; i < sok::kBrickVoxels; ++i) f[i] = half_to_float(h[i]);
    src = wide_.data();
    n = wide_.size();
  }
  encoder_.encode(src, n, out_, /*always_compress=*/true);
  ChunkBytes c{ChunkKind::kEncoded, nullptr, arena.size(), out_.size()};
  arena.insert(arena.end(), out_.begin(), out_.end());
  return c;
}

}  // namespace sokudo
