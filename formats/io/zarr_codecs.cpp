#include "formats/io/zarr_codecs.h"

#include <blosc.h>
#include <libdeflate.h>
#include <lz4.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <numeric>

#include "formats/archive/dtype.h"
#include "formats/io/crc32c.h"

namespace sokudo {

namespace {

Status bad(const std::string& what, const std::string& msg) { return error(ErrorCode::kFormat, what + ": " + msg); }

Result<ZarrByteCodec> byte_codec_named(const std::string& name, const std::string& what) {
  if (name == "blosc" || name == "numcodecs.blosc") return ZarrByteCodec::kBlosc;
  if (name == "zstd" || name == "numcodecs.zstd") return ZarrByteCodec::kZstd;
  if (name == "gzip" || name == "numcodecs.gzip") return ZarrByteCodec::kGzip;
  if (name == "zlib" || name == "numcodecs.zlib") return ZarrByteCodec::kZlib;
  if (name == "lz4" || name == "numcodecs.lz4") return ZarrByteCodec::kLz4;
  if (name == "crc32c") return ZarrByteCodec::kCrc32c;
  return error(ErrorCode::kUnsupported, what + ": codec '" + name +
                                            "' is not supported (blosc, zstd, gzip, zlib, lz4, crc32c, bytes, "
                                            "transpose, sharding_indexed are)");
}

Status inflate(ZarrByteCodec c, const unsigned char* src, size_t n, unsigned char* dst, size_t cap, size_t& out) {
  struct FreeD {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  thread_local std::unique_ptr<libdeflate_decompressor, FreeD> d(libdeflate_alloc_decompressor());
  const auto r = c == ZarrByteCodec::kGzip ? libdeflate_gzip_decompress(d.get(), src, n, dst, cap, &out)
                                           : libdeflate_zlib_decompress(d.get(), src, n, dst, cap, &out);
  return r == LIBDEFLATE_SUCCESS ? Status::ok() : error(ErrorCode::kFormat, "");
}

// One bytes-to-bytes decode step: src[n] -> dst (at most cap bytes), out = bytes produced.
Status decode_step(ZarrByteCodec c, const unsigned char* src, size_t n, std::vector<unsigned char>& dst, size_t cap,
                   const std::string& what) {
  dst.resize(cap);
  size_t out = 0;
  switch (c) {
    case ZarrByteCodec::kBlosc: {
      size_t nbytes = 0;
      if (n < BLOSC_MIN_HEADER_LENGTH || blosc_cbuffer_validate(src, n, &nbytes) != 0 || nbytes > cap)
        return bad(what, "not a valid blosc buffer (or larger than the chunk)");
      const int r = blosc_decompress_ctx(src, dst.data(), cap, 1);
      if (r < 0) return bad(what, "blosc decompression failed (" + std::to_string(r) + ")");
      out = size_t(r);
      break;
    }
    case ZarrByteCodec::kZstd: {
      thread_local std::unique_ptr<ZSTD_DCtx, size_t (*)(ZSTD_DCtx*)> z(ZSTD_createDCtx(), ZSTD_freeDCtx);
      const size_t r = ZSTD_decompressDCtx(z.get(), dst.data(), cap, src, n);
      if (ZSTD_isError(r)) return bad(what, std::string("zstd: ") + ZSTD_getErrorName(r));
      out = r;
      break;
    }
    case ZarrByteCodec::kGzip:
    case ZarrByteCodec::kZlib:
      if (!inflate(c, src, n, dst.data(), cap, out))
        return bad(what, std::string(zarr_byte_codec_name(c)) + " stream is damaged or too long");
      break;
    case ZarrByteCodec::kLz4: {
      if (n < 4) return bad(what, "lz4 chunk shorter than its size header");
      const uint32_t size = uint32_t(src[0]) | uint32_t(src[1]) << 8 | uint32_t(src[2]) << 16 | uint32_t(src[3]) << 24;
      if (size > cap) return bad(what, "lz4 chunk declares " + std::to_string(size) + " bytes, more than the chunk");
      const int r = LZ4_decompress_safe(reinterpret_cast<const char*>(src + 4), reinterpret_cast<char*>(dst.data()),
                                        int(n - 4), int(size));
      if (r != int(size)) return bad(what, "lz4 block is damaged");
      out = size;
      break;
    }
    case ZarrByteCodec::kCrc32c: {
      if (n < 4) return bad(what, "shorter than its CRC-32C");
      const uint32_t stored =
          uint32_t(src[n - 4]) | uint32_t(src[n - 3]) << 8 | uint32_t(src[n - 2]) << 16 | uint32_t(src[n - 1]) << 24;
      if (crc32c(src, n - 4) != stored) return bad(what, "CRC-32C does not match (damaged chunk)");
      if (n - 4 > cap) return bad(what, "larger than the chunk");
      std::memcpy(dst.data(), src, n - 4);
      out = n - 4;
      break;
    }
  }
  dst.resize(out);
  return Status::ok();
}

}  // namespace

const char* zarr_byte_codec_name(ZarrByteCodec c) {
  switch (c) {
    case ZarrByteCodec::kBlosc:
      return "blosc";
    case ZarrByteCodec::kZstd:
      return "zstd";
    case ZarrByteCodec::kGzip:
      return "gzip";
    case ZarrByteCodec::kZlib:
      return "zlib";
    case ZarrByteCodec::kLz4:
      return "lz4";
    case ZarrByteCodec::kCrc32c:
      return "crc32c";
  }
  return "?";
}

static Result<ZarrChunkCodecs> parse_zarr_v3_codecs_unchecked(const nlohmann::json& codecs, size_t ndim,
                                                              const std::string& what) {
  ZarrChunkCodecs c;
  c.order.resize(ndim);
  std::iota(c.order.begin(), c.order.end(), size_t(0));
  if (!codecs.is_array()) return bad(what, "'codecs' is not a list");
  bool have_bytes = false;
  for (const auto& codec : codecs) {
    const std::string name = codec.is_object() ? codec.value("name", "") : "";
    const auto cfg =
        codec.is_object() && codec.contains("configuration") ? codec["configuration"] : nlohmann::json::object();
    if (name == "transpose") {
      if (have_bytes) return bad(what, "transpose after bytes");
      std::vector<size_t> o;
      for (const auto& x : cfg.value("order", nlohmann::json::array()))
        o.push_back(x.is_number_unsigned() && x.get<uint64_t>() < ndim ? size_t(x.get<uint64_t>()) : ndim);
      std::vector<size_t> sorted = o;
      std::sort(sorted.begin(), sorted.end());
      if (o.size() != ndim || sorted != c.order) return bad(what, "transpose order is not a permutation of the axes");
      std::vector<size_t> composed(ndim);  // successive transposes compose
      for (size_t i = 0; i < ndim; ++i) composed[i] = c.order[o[i]];
      c.order = composed;
    } else if (name == "bytes") {
      have_bytes = true;
      c.big_endian = cfg.value("endian", "little") == "big";
    } else {
      if (!have_bytes) return bad(what, "codec '" + name + "' before the bytes codec");
      auto b = byte_codec_named(name, what);
      if (!b) return b.status();
      c.byte_codecs.push_back(*b);
    }
  }
  if (!have_bytes) return bad(what, "no bytes codec");
  return c;
}

static Result<ZarrChunkCodecs> parse_zarr_v2_codecs_unchecked(const nlohmann::json& compressor,
                                                              const nlohmann::json& filters, const std::string& order,
                                                              bool big_endian, size_t ndim, const std::string& what) {
  if (!filters.is_null() && !(filters.is_array() && filters.empty()))
    return error(ErrorCode::kUnsupported, what + ": v2 filters are not supported (" + filters.dump() + ")");
  ZarrChunkCodecs c;
  c.big_endian = big_endian;
  c.order.resize(ndim);
  std::iota(c.order.begin(), c.order.end(), size_t(0));
  if (order == "F")
    std::reverse(c.order.begin(), c.order.end());
  else if (order != "C")
    return bad(what, "order '" + order + "' is neither C nor F");
  if (!compressor.is_null()) {
    auto b = byte_codec_named(compressor.is_object() ? compressor.value("id", "") : "", what);
    if (!b) return b.status();
    c.byte_codecs.push_back(*b);
  }
  return c;
}

Result<ZarrChunkCodecs> parse_zarr_v3_codecs(const nlohmann::json& codecs, size_t ndim, const std::string& what) {
  try {
    return parse_zarr_v3_codecs_unchecked(codecs, ndim, what);
  } catch (const nlohmann::json::exception& e) {
    return bad(what, std::string("malformed codecs (") + e.what() + ")");
  }
}

Result<ZarrChunkCodecs> parse_zarr_v2_codecs(const nlohmann::json& compressor, const nlohmann::json& filters,
                                             const std::string& order, bool big_endian, size_t ndim,
                                             const std::string& what) {
  try {
    return parse_zarr_v2_codecs_unchecked(compressor, filters, order, big_endian, ndim, what);
  } catch (const nlohmann::json::exception& e) {
    return bad(what, std::string("malformed compressor or filters (") + e.what() + ")");
  }
}

Status decode_zarr_chunk(const ZarrChunkCodecs& c, const unsigned char* src, size_t n, size_t elem_size,
                         unsigned char* dst, size_t expected, const std::string& what) {
  std::vector<unsigned char> a, b;  // freed with the call: a worker keeps no chunk-sized buffers
  const unsigned char* cur = src;
  size_t len = n;
  // A step before the last produces another codec's output: at most the chunk's size plus what a
  // compressor may add to incompressible data (zstd, deflate, blosc: well under 1/8 + 64 KiB).
  for (size_t i = c.byte_codecs.size(); i-- > 0;) {
    auto& out = (i % 2) ? a : b;
    const size_t cap = i == 0 ? expected : expected + expected / 8 + 65536;
    if (auto s = decode_step(c.byte_codecs[i], cur, len, out, cap, what); !s) return s;
    cur = out.data();
    len = out.size();
  }
  if (len != expected)
    return bad(what, "decodes to " + std::to_string(len) + " bytes, the chunk holds " + std::to_string(expected));
  std::memcpy(dst, cur, expected);
  if (c.big_endian && elem_size > 1) byteswap_inplace(dst, expected / elem_size, elem_size);
  return Status::ok();
}

std::vector<uint64_t> zarr_chunk_strides(const std::vector<uint64_t>& shape, const std::vector<size_t>& order) {
  std::vector<uint64_t> stride(shape.size());
  uint64_t s = 1;
  for (size_t i = order.size(); i-- > 0;) {  // stored axis i: the last varies fastest
    stride[order[i]] = s;
    s *= shape[order[i]];
  }
  return stride;
}

}  // namespace sokudo
