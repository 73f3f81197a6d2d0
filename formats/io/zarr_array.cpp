#include "formats/io/zarr_array.h"

#include <charconv>
#include <cmath>
#include <cstring>
#include <optional>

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

namespace sokudo {

namespace {

// zarr_format is exactly the integer v (a huge float must not be converted to int: UB).
bool is_format(const nlohmann::json& j, int v) {
  return j.is_object() && j.contains("zarr_format") && j["zarr_format"].is_number_integer() &&
         j["zarr_format"].get<int64_t>() == v;
}

Status meta_error(const std::string& what, const std::string& msg) {
  return error(ErrorCode::kFormat, what + ": " + msg);
}

// The element type whose Zarr spelling `spelled(t)` is `s` (every DType, dtype_valid's range).
template <typename Spelling>
std::optional<DType> dtype_spelled(const std::string& s, Spelling spelled) {
  for (uint8_t raw = 1; dtype_valid(raw); ++raw)
    if (s == spelled(DType(raw))) return DType(raw);
  return std::nullopt;
}

std::optional<DType> dtype_from_v3(const std::string& s) {
  return dtype_spelled(s, [](DType t) { return std::string(zarr_v3_data_type(t)); });
}

// "<u2", ">f4", "|u1" -> the type and whether it is big-endian.
std::optional<DType> dtype_from_v2(const std::string& s, bool& big) {
  if (s.size() < 3 || (s[0] != '<' && s[0] != '>' && s[0] != '|')) return std::nullopt;
  big = s[0] == '>';
  return dtype_spelled(s.substr(1), [](DType t) { return zarr_v2_dtype(t).substr(1); });
}

Result<double> parse_fill(const nlohmann::json& f, DType t, const std::string& what) {
  if (f.is_null()) return 0.0;
  if (f.is_number()) return f.get<double>();
  if (f.is_string()) {
    const std::string s = f.get<std::string>();
    if (s == "NaN") return std::nan("");
    if (s == "Infinity") return HUGE_VAL;
    if (s == "-Infinity") return -HUGE_VAL;
    if (s.rfind("0x", 0) == 0 && (t == DType::kF32 || t == DType::kF64)) {
      uint64_t bits = 0;
      const auto [end, ec] = std::from_chars(s.data() + 2, s.data() + s.size(), bits, 16);
      if (ec != std::errc() || end != s.data() + s.size()) return meta_error(what, "fill_value '" + s + "'");
      if (t == DType::kF64) {
        double d;
        std::memcpy(&d, &bits, 8);
        return d;
      }
      float fl;
      const uint32_t b = uint32_t(bits);
      std::memcpy(&fl, &b, 4);
      return double(fl);
    }
  }
  return meta_error(what, "fill_value " + f.dump() + " is not a value of " + dtype_name(t));
}

Result<std::vector<uint64_t>> positive_list(const nlohmann::json& j, const char* name, size_t ndim,
                                            const std::string& what) {
  if (!j.contains(name) || !j[name].is_array() || j[name].size() != ndim)
    return meta_error(what, std::string("'") + name + "' must list " + std::to_string(ndim) + " sizes");
  std::vector<uint64_t> out;
  for (const auto& v : j[name]) {
    if (!v.is_number_unsigned() || v.get<uint64_t>() == 0 || v.get<uint64_t>() > (uint64_t(1) << 40))
      return meta_error(what, std::string("'") + name + "' holds " + v.dump() + ", not a size from 1 to 2^40");
    out.push_back(v.get<uint64_t>());
  }
  return out;
}

std::string dims_text(const std::vector<uint64_t>& d) {
  std::string s;
  for (size_t i = 0; i < d.size(); ++i) s += (i ? "x" : "") + std::to_string(d[i]);
  return s;
}

std::string codecs_text(const ZarrChunkCodecs& c) {
  std::string s;
  for (auto b : c.byte_codecs) s += std::string(s.empty() ? "" : "+") + zarr_byte_codec_name(b);
  return s.empty() ? "uncompressed" : s;
}

Status parse_sharding(const nlohmann::json& cfg, ZarrArrayMeta& m, const std::string& what) {
  auto inner = positive_list(cfg, "chunk_shape", m.shape.size(), what + " sharding_indexed");
  if (!inner) return inner.status();
  m.shard_shape = m.chunk_shape;
  m.chunk_shape = *inner;
  for (size_t i = 0; i < m.shape.size(); ++i)
    if (m.shard_shape[i] % m.chunk_shape[i] != 0)
      return meta_error(what, "shard shape " + dims_text(m.shard_shape) + " is not a multiple of the inner chunk " +
                                  dims_text(m.chunk_shape));
  auto c = parse_zarr_v3_codecs(cfg.value("codecs", nlohmann::json::array()), m.shape.size(), what);
  if (!c) return c.status();
  m.codecs = *c;
  m.index_at_start = cfg.value("index_location", "end") == "start";
  const auto ic = cfg.value("index_codecs", nlohmann::json::array());
  m.index_crc = false;
  for (const auto& x : ic) {
    const std::string n = x.value("name", "");
    if (n == "crc32c")
      m.index_crc = true;
    else if (n != "bytes" || (x.contains("configuration") && x["configuration"].value("endian", "little") != "little"))
      return error(ErrorCode::kUnsupported, what + ": shard index codec " + x.dump() +
                                                " (only little-endian bytes "
                                                "and crc32c are supported)");
  }
  return Status::ok();
}

}  // namespace

static Result<ZarrArrayMeta> parse_zarr_v2_array_unchecked(const nlohmann::json& j, const std::string& what) {
  ZarrArrayMeta m;
  m.zarr_format = 2;
  if (!is_format(j, 2)) return meta_error(what, ".zarray is not zarr_format 2");
  if (!j.contains("shape") || !j["shape"].is_array()) return meta_error(what, ".zarray has no shape");
  const size_t nd = j["shape"].size();
  auto shape = positive_list(j, "shape", nd, what);
  auto chunks = positive_list(j, "chunks", nd, what);
  if (!shape) return shape.status();
  if (!chunks) return chunks.status();
  m.shape = *shape;
  m.chunk_shape = *chunks;
  bool big = false;
  const std::string dt = j.contains("dtype") && j["dtype"].is_string() ? j["dtype"].get<std::string>() : "";
  auto t = dtype_from_v2(dt, big);
  if (!t) return error(ErrorCode::kUnsupported, what + ": dtype '" + dt + "' is not supported (integers and floats)");
  m.dtype = *t;
  auto fill = parse_fill(j.value("fill_value", nlohmann::json()), m.dtype, what);
  if (!fill) return fill.status();
  m.fill = *fill;
  const std::string sep = j.value("dimension_separator", ".");
  if (sep != "." && sep != "/") return meta_error(what, "dimension_separator '" + sep + "'");
  m.separator = sep[0];
  auto c = parse_zarr_v2_codecs(j.value("compressor", nlohmann::json()), j.value("filters", nlohmann::json()),
                                j.value("order", "C"), big, nd, what);
  if (!c) return c.status();
  m.codecs = *c;
  m.description = "Zarr v2, chunks " + dims_text(m.chunk_shape) + ", " + codecs_text(m.codecs);
  return m;
}

static Result<ZarrArrayMeta> parse_zarr_v3_array_unchecked(const nlohmann::json& j, const std::string& what) {
  ZarrArrayMeta m;
  if (!is_format(j, 3) || j.value("node_type", "") != "array")
    return meta_error(what, "zarr.json is not a Zarr v3 array");
  if (!j.contains("shape") || !j["shape"].is_array()) return meta_error(what, "zarr.json has no shape");
  const size_t nd = j["shape"].size();
  auto shape = positive_list(j, "shape", nd, what);
  if (!shape) return shape.status();
  m.shape = *shape;
  const auto grid = j.value("chunk_grid", nlohmann::json::object());
  if (grid.value("name", "") != "regular") return error(ErrorCode::kUnsupported, what + ": chunk_grid is not regular");
  auto chunks = positive_list(grid.value("configuration", nlohmann::json::object()), "chunk_shape", nd, what);
  if (!chunks) return chunks.status();
  m.chunk_shape = *chunks;
  const std::string dt = j.value("data_type", "");
  auto t = dtype_from_v3(dt);
  if (!t)
    return error(ErrorCode::kUnsupported, what + ": data_type '" + dt + "' is not supported (integers and floats)");
  m.dtype = *t;
  auto fill = parse_fill(j.value("fill_value", nlohmann::json()), m.dtype, what);
  if (!fill) return fill.status();
  m.fill = *fill;
  const auto keys = j.value("chunk_key_encoding", nlohmann::json::object());
  const bool v2_keys = keys.value("name", "default") == "v2";
  const std::string sep =
      keys.value("configuration", nlohmann::json::object()).value("separator", std::string(v2_keys ? "." : "/"));
  if (sep != "." && sep != "/") return meta_error(what, "chunk key separator '" + sep + "'");
  m.separator = sep[0];
  m.key_prefix = v2_keys ? "" : std::string("c") + m.separator;
  const auto codecs = j.value("codecs", nlohmann::json::array());
  if (codecs.size() == 1 && codecs[0].value("name", "") == "sharding_indexed") {
    if (auto s = parse_sharding(codecs[0].value("configuration", nlohmann::json::object()), m, what); !s) return s;
    m.description = "Zarr v3, shards " + dims_text(m.shard_shape) + ", chunks " + dims_text(m.chunk_shape) + ", " +
                    codecs_text(m.codecs);
    return m;
  }
  auto c = parse_zarr_v3_codecs(codecs, nd, what);
  if (!c) return c.status();
  m.codecs = *c;
  m.description = "Zarr v3, chunks " + dims_text(m.chunk_shape) + ", " + codecs_text(m.codecs);
  return m;
}

namespace {

// Sizes from the metadata must describe chunks a reader can hold: at most 2 GiB of elements per
// chunk and 2^24 chunks per shard, every product checked before it is formed.
Status check_sizes(const ZarrArrayMeta& m, const std::string& what) {
  uint64_t bytes = dtype_size(m.dtype);
  for (uint64_t c : m.chunk_shape) {
    if (bytes > (uint64_t(1) << 31) / c)
      return error(ErrorCode::kUnsupported, what + ": chunks of " + dims_text(m.chunk_shape) + " x " +
                                                std::to_string(dtype_size(m.dtype)) + " bytes exceed 2 GiB");
    bytes *= c;
  }
  uint64_t inner = 1;
  for (size_t i = 0; i < m.shard_shape.size(); ++i) {
    const uint64_t per = m.shard_shape[i] / m.chunk_shape[i];
    if (inner > (uint64_t(1) << 24) / per)
      return error(ErrorCode::kUnsupported,
                   what + ": shards of " + dims_text(m.shard_shape) + " hold more than 2^24 inner chunks");
    inner *= per;
  }
  return Status::ok();
}

// A JSON value of the wrong type (nlohmann throws on it) is a malformed file, not a crash.
template <typename F>
Result<ZarrArrayMeta> parse_checked(F&& parse, const std::string& what) {
  try {
    auto m = parse();
    if (!m) return m;
    if (auto s = check_sizes(*m, what); !s) return s;
    return m;
  } catch (const nlohmann::json::exception& e) {
    return error(ErrorCode::kFormat, what + ": malformed array metadata (" + e.what() + ")");
  }
}

}  // namespace

Result<ZarrArrayMeta> parse_zarr_v2_array(const nlohmann::json& zarray, const std::string& what) {
  return parse_checked([&] { return parse_zarr_v2_array_unchecked(zarray, what); }, what);
}

Result<ZarrArrayMeta> parse_zarr_v3_array(const nlohmann::json& zarr_json, const std::string& what) {
  return parse_checked([&] { return parse_zarr_v3_array_unchecked(zarr_json, what); }, what);
}

std::string zarr_file_key(const ZarrArrayMeta& m, std::span<const uint64_t> coords) {
  std::string k = m.key_prefix;
  for (size_t i = 0; i < coords.size(); ++i) {
    if (i) k += m.separator;
    k += std::to_string(coords[i]);
  }
  if (coords.empty()) k += "0";
  return k;
}

}  // namespace sokudo
