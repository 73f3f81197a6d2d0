// Zarr array metadata, v2 (`.zarray`) and v3 (`zarr.json`), for the arrays sokudo writes:
// C-order chunks, one zstd codec, v3 optionally sharded (`sharding_indexed`, index [bytes,
// crc32c] at the end of the shard). Chunk keys use "/" in both versions. Shapes are listed
// slowest axis first, as Zarr does (t, z, y, x), the reverse of sokudo's x-fastest dims.
// Shard files: formats/io/zarr_shard.h. Multiscale groups: formats/io/ome_ngff.h.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formats/archive/dtype.h"
#include "formats/archive/status.h"
#include "formats/io/zarr_codecs.h"

namespace sokudo {

struct ZarrArraySpec {
  std::vector<uint64_t> shape;        // slowest axis first
  std::vector<uint64_t> chunk_shape;  // (inner) chunk shape, slowest first
  std::vector<uint64_t> shard_shape;  // v3 only: shard shape, a multiple of chunk_shape; empty: unsharded
  DType dtype = DType::kU8;           // little-endian on disk
  uint64_t fill_bits = 0;             // fill value as the dtype's bit pattern
  int zstd_level = 3;                 // recorded in the codec configuration
  std::vector<std::string> dimension_names;
  nlohmann::json attributes = nlohmann::json::object();
};

// "uint8" ... "float64" (Zarr v3 data_type); "|u1", "<u2" ... "<f8" (Zarr v2 dtype).
const char* zarr_v3_data_type(DType t);
std::string zarr_v2_dtype(DType t);
// The fill value as both versions spell it: a number, or "NaN" / "Infinity" / "-Infinity".
nlohmann::json zarr_fill_value(DType t, uint64_t bits);

nlohmann::json zarr_v3_array_metadata(const ZarrArraySpec& spec);
nlohmann::json zarr_v2_array_metadata(const ZarrArraySpec& spec);

// The key of a chunk (v2) or shard (v3) below its array: "0/1/2" (v2), "c/0/1/2" (v3).
std::string zarr_chunk_key(int zarr_format, std::span<const uint64_t> coords);

}  // namespace sokudo

namespace sokudo {

// A Zarr array as read from its metadata (`.zarray` or `zarr.json`), either version.
struct ZarrArrayMeta {
  int zarr_format = 3;
  std::vector<uint64_t> shape;        // slowest first
  std::vector<uint64_t> chunk_shape;  // of one stored chunk: the inner chunk when sharded
  DType dtype = DType::kU8;
  double fill = 0;                    // every missing chunk reads as this
  std::string key_prefix;             // "c/" (v3 default encoding) or ""
  char separator = '/';               // between chunk coordinates in keys
  ZarrChunkCodecs codecs;             // of a chunk (inner chunk when sharded)
  std::vector<uint64_t> shard_shape;  // sharded: the shard (file) shape; empty: unsharded
  bool index_at_start = false;
  bool index_crc = true;    // index_codecs [bytes, crc32c] (else [bytes])
  std::string description;  // "Zarr v3, sharded 64x128x128, chunks 32x32x64, zstd"
};

// Parses an array's metadata; `what` names the array (its directory) in errors.
Result<ZarrArrayMeta> parse_zarr_v2_array(const nlohmann::json& zarray, const std::string& what);
Result<ZarrArrayMeta> parse_zarr_v3_array(const nlohmann::json& zarr_json, const std::string& what);

// The key of a stored file (chunk or shard) with these grid coordinates, e.g. "c/0/1/2".
std::string zarr_file_key(const ZarrArrayMeta& m, std::span<const uint64_t> coords);

}  // namespace sokudo
