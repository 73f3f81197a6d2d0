#include "formats/io/zarr_array.h"

#include <cmath>
#include <cstring>

namespace sokudo {

namespace {

nlohmann::json zstd_codec_v3(int level) {
  return {{"name", "zstd"}, {"configuration", {{"level", level}, {"checksum", false}}}};
}

nlohmann::json bytes_codec_v3() { return {{"name", "bytes"}, {"configuration", {{"endian", "little"}}}}; }

nlohmann::json float_json(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
  return v;
}

}  // namespace

const char* zarr_v3_data_type(DType t) {
  switch (t) {
    case DType::kU8:
      return "uint8";
    case DType::kI8:
      return "int8";
    case DType::kU16:
      return "uint16";
    case DType::kI16:
      return "int16";
    case DType::kU32:
      return "uint32";
    case DType::kI32:
      return "int32";
    case DType::kU64:
      return "uint64";
    case DType::kI64:
      return "int64";
    case DType::kF16:
      return "float16";
    case DType::kF32:
      return "float32";
    case DType::kF64:
      return "float64";
  }
  return "?";
}

std::string zarr_v2_dtype(DType t) {
  const size_t n = dtype_size(t);
  const char kind = dtype_is_float(t) ? 'f' : dtype_is_signed(t) ? 'i' : 'u';
  return std::string(n == 1 ? "|" : "<") + kind + std::to_string(n);
}

nlohmann::json zarr_fill_value(DType t, uint64_t bits) {
  switch (t) {
    case DType::kF16:
      return float_json(half_to_float(uint16_t(bits)));
    case DType::kF32: {
      float f;
      const uint32_t b = uint32_t(bits);
      std::memcpy(&f, &b, 4);
      return float_json(f);
    }
    case DType::kF64: {
      double d;
      std::memcpy(&d, &bits, 8);
      return float_json(d);
    }
    default:
      break;
  }
  const size_t n = dtype_size(t);
  const uint64_t mask = n == 8 ? ~uint64_t(0) : (uint64_t(1) << (8 * n)) - 1;
  const uint64_t u = bits & mask;
  if (!dtype_is_signed(t)) return u;
  const uint64_t sign = uint64_t(1) << (8 * n - 1);
  return int64_t((u ^ sign) - sign);  // sign-extend
}

nlohmann::json zarr_v3_array_metadata(const ZarrArraySpec& s) {
  const bool sharded = !s.shard_shape.empty();
  nlohmann::json inner = nlohmann::json::array({bytes_codec_v3(), zstd_codec_v3(s.zstd_level)});
  nlohmann::json codecs = inner;
  if (sharded) {
    nlohmann::json index = nlohmann::json::array({bytes_codec_v3(), {{"name", "crc32c"}}});
    codecs = nlohmann::json::array(
        {{{"name", "sharding_indexed"},
          {"configuration",
           {{"chunk_shape", s.chunk_shape}, {"codecs", inner}, {"index_codecs", index}, {"index_location", "end"}}}}});
  }
  nlohmann::json m = {
      {"zarr_format", 3},
      {"node_type", "array"},
      {"shape", s.shape},
      {"data_type", zarr_v3_data_type(s.dtype)},
      {"chunk_grid",
       {{"name", "regular"}, {"configuration", {{"chunk_shape", sharded ? s.shard_shape : s.chunk_shape}}}}},
      {"chunk_key_encoding", {{"name", "default"}, {"configuration", {{"separator", "/"}}}}},
      {"fill_value", zarr_fill_value(s.dtype, s.fill_bits)},
      {"codecs", codecs},
      {"attributes", s.attributes},
  };
  if (!s.dimension_names.empty()) m["dimension_names"] = s.dimension_names;
  return m;
}

nlohmann::json zarr_v2_array_metadata(const ZarrArraySpec& s) {
  return {
      {"zarr_format", 2},
      {"shape", s.shape},
      {"chunks", s.chunk_shape},
      {"dtype", zarr_v2_dtype(s.dtype)},
      {"compressor", {{"id", "zstd"}, {"level", s.zstd_level}}},
      {"fill_value", zarr_fill_value(s.dtype, s.fill_bits)},
      {"order", "C"},
      {"filters", nullptr},
      {"dimension_separator", "/"},
  };
}

std::string zarr_chunk_key(int zarr_format, std::span<const uint64_t> coords) {
  std::string key = zarr_format == 3 ? "c" : "";
  for (uint64_t c : coords) {
    if (!key.empty()) key += '/';
    key += std::to_string(c);
  }
  return key;
}

}  // namespace sokudo
