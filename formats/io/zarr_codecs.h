// The chunk codecs sokudo reads in Zarr arrays (v2 compressors and v3 codec chains): blosc
// (c-blosc 1: lz4, zstd, blosclz, zlib; shuffle and bitshuffle are in its own header), zstd,
// gzip and zlib (libdeflate), numcodecs' lz4 (a 4-byte size, then an LZ4 block), crc32c, the
// byte order, and the element order (v3 `transpose`, v2 `order: "F"`), which decoding keeps as
// strides instead of moving bytes. Sharding is the array's business (formats/io/zarr_array.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formats/archive/status.h"

namespace sokudo {

enum class ZarrByteCodec { kBlosc, kZstd, kGzip, kZlib, kLz4, kCrc32c };
const char* zarr_byte_codec_name(ZarrByteCodec c);

struct ZarrChunkCodecs {
  std::vector<ZarrByteCodec> byte_codecs;  // in encode order; decoding runs them backwards
  bool big_endian = false;
  // The stored element order: stored axis i is array axis order[i] (identity: C order).
  std::vector<size_t> order;
};

// v3 `codecs` (without sharding_indexed) for an array of `ndim` dimensions.
Result<ZarrChunkCodecs> parse_zarr_v3_codecs(const nlohmann::json& codecs, size_t ndim, const std::string& what);
// v2 `compressor`, `filters` and `order`; the byte order comes from the dtype string.
Result<ZarrChunkCodecs> parse_zarr_v2_codecs(const nlohmann::json& compressor, const nlohmann::json& filters,
                                             const std::string& order, bool big_endian, size_t ndim,
                                             const std::string& what);

// Decodes one stored chunk into exactly `expected` bytes at dst (stored element order, host
// byte order). `what` names the array and chunk key in errors (kFormat).
Status decode_zarr_chunk(const ZarrChunkCodecs& c, const unsigned char* src, size_t n, size_t elem_size,
                         unsigned char* dst, size_t expected, const std::string& what);

// Element strides (in elements) of a chunk of `shape` stored in `order` (see ZarrChunkCodecs).
std::vector<uint64_t> zarr_chunk_strides(const std::vector<uint64_t>& shape, const std::vector<size_t>& order);

}  // namespace sokudo
