// Fuzz target: what sokudo's Zarr reader does with bytes from a store (formats/io/zarr_*.h):
// parse array metadata (v2 .zarray, v3 zarr.json), OME-NGFF attributes, decode a chunk through
// a codec chain, decode a shard index.
//
// Input: byte 0 picks the step (mod 5): 0 .zarray, 1 zarr.json, 2 OME attributes, 3 a chunk, 4 a
// shard index. For a chunk, byte 1 picks the codec chain (its low 3 bits: blosc, zstd, gzip,
// zlib, lz4, crc32c+zstd, none) and bits 4-5 the element size; byte 2 the chunk size in KiB
// (1..256); the rest is the stored chunk. For a shard index, byte 1 is the chunk count.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "formats/io/ome_ngff.h"
#include "formats/io/zarr_array.h"
#include "formats/io/zarr_codecs.h"
#include "formats/io/zarr_shard.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

namespace {

void chunk(const uint8_t* data, size_t size) {
  if (size < 3) return;
  static const ZarrByteCodec kChains[][2] = {
      {ZarrByteCodec::kBlosc, ZarrByteCodec::kBlosc}, {ZarrByteCodec::kZstd, ZarrByteCodec::kZstd},
      {ZarrByteCodec::kGzip, ZarrByteCodec::kGzip},   {ZarrByteCodec::kZlib, ZarrByteCodec::kZlib},
      {ZarrByteCodec::kLz4, ZarrByteCodec::kLz4},     {ZarrByteCodec::kZstd, ZarrByteCodec::kCrc32c},
  };
  ZarrChunkCodecs c;
  const unsigned pick = data[1] & 7;
  if (pick < 6) {
    c.byte_codecs.push_back(kChains[pick][0]);
    if (kChains[pick][1] != kChains[pick][0]) c.byte_codecs.push_back(kChains[pick][1]);
  }
  c.big_endian = (data[1] & 8) != 0;
  const size_t elem = size_t(1) << ((data[1] >> 4) & 3);
  const size_t expected = (size_t(data[2]) + 1) * 1024;
  static std::vector<unsigned char> dst(256 * 1024);
  const std::vector<unsigned char> stored(data + 3, data + size);  // own allocation: ASan sees overreads
  (void)decode_zarr_chunk(c, stored.data(), stored.size(), elem, dst.data(), expected, "fuzz chunk");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int step = data[0] % 5;
  if (step == 3) {
    chunk(data, size);
    return 0;
  }
  if (step == 4) {
    if (size < 2) return 0;
    const std::vector<unsigned char> index(data + 2, data + size);
    (void)decode_zarr_shard_index(index, data[1], index.size() + 1000, "fuzz shard");
    return 0;
  }
  const auto j = nlohmann::json::parse(data + 1, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;
  if (step == 0) (void)parse_zarr_v2_array(j, "fuzz");
  if (step == 1) (void)parse_zarr_v3_array(j, "fuzz");
  if (step == 2) {
    std::string version;
    (void)parse_ome_multiscales(j, version, "fuzz");
  }
  return 0;
}
