#include "formats/io/hdf5_filters.h"

#include <hdf5.h>
#include <libdeflate.h>
#include <lz4.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <memory>

namespace sokudo {

namespace {

constexpr int kFilterLz4 = 32004;
constexpr int kFilterBitshuffle = 32008;
constexpr int kFilterZstd = 32015;
constexpr size_t kMaxLz4Block = 0x7E000000;  // LZ4_MAX_INPUT_SIZE: LZ4 takes sizes as int
constexpr unsigned kBitshuffleLz4 = 2;       // cd[4]: 0 none, 2 lz4 (3, zstd, came with bitshuffle 0.4)

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

libdeflate_decompressor* thread_decompressor() {
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> d(libdeflate_alloc_decompressor());
  return d.get();
}

uint64_t be64(const unsigned char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = v << 8 | p[i];
  return v;
}

uint32_t be32(const unsigned char* p) {
  return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3];
}

// HDF5's Fletcher-32 (H5checksum.c): 16-bit words taken big-endian, sums folded every 360 words.
uint32_t fletcher32(const unsigned char* data, size_t bytes) {
  uint32_t s1 = 0, s2 = 0;
  size_t words = bytes / 2;
  while (words) {
    size_t n = std::min<size_t>(words, 360);
    words -= n;
    for (; n; --n, data += 2) {
      s1 += (uint32_t(data[0]) << 8) | data[1];
      s2 += s1;
    }
    s1 = (s1 & 0xffff) + (s1 >> 16);
    s2 = (s2 & 0xffff) + (s2 >> 16);
  }
  if (bytes % 2) {
    s1 += uint32_t(*data) << 8;
    s2 += s1;
    s1 = (s1 & 0xffff) + (s1 >> 16);
    s2 = (s2 & 0xffff) + (s2 >> 16);
  }
  s1 = (s1 & 0xffff) + (s1 >> 16);
  s2 = (s2 & 0xffff) + (s2 >> 16);
  return (s2 << 16) | s1;
}

// libhdf5 also accepts the checksum with the bytes of each 16-bit half swapped (files written by
// HDF5 1.6 / 1.8.0 on some hosts).
std::string check_fletcher32(const unsigned char* data, size_t* n) {
  if (*n < 4) return "is too short for its Fletcher-32 checksum";
  *n -= 4;
  const unsigned char* p = data + *n;
  const uint32_t stored = uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
  const uint32_t computed = fletcher32(data, *n);
  const uint32_t swapped = ((computed & 0x00ff00ffu) << 8) | ((computed & 0xff00ff00u) >> 8);
  return stored == computed || stored == swapped ? "" : "fails its Fletcher-32 checksum";
}

// Byte k of element i was stored at k * count + i.
void unshuffle(const unsigned char* in, unsigned char* out, size_t bytes, size_t es) {
  const size_t count = bytes / es;
  if (es == 2) {
    const unsigned char *lo = in, *hi = in + count;
    for (size_t i = 0; i < count; ++i) {
      out[2 * i] = lo[i];
      out[2 * i + 1] = hi[i];
    }
  } else {
    for (size_t k = 0; k < es; ++k)
      for (size_t i = 0; i < count; ++i) out[i * es + k] = in[k * count + i];
  }
  std::memcpy(out + count * es, in + count * es, bytes - count * es);
}

std::string inflate(const unsigned char* in, size_t n, unsigned char* out, size_t expect) {
  if (libdeflate_zlib_decompress(thread_decompressor(), in, n, out, expect, nullptr) != LIBDEFLATE_SUCCESS)
    return "does not inflate to its " + std::to_string(expect) + " bytes";
  return "";
}

// One LZ4 block of c stored bytes that must decode to exactly n (both within LZ4's int sizes).
bool lz4_block(const unsigned char* in, size_t c, unsigned char* out, size_t n) {
  const int r = LZ4_decompress_safe(reinterpret_cast<const char*>(in), reinterpret_cast<char*>(out), int(c), int(n));
  return r >= 0 && size_t(r) == n;
}

// The LZ4 plugin's framing (see the header).
std::string lz4_frames(const unsigned char* in, size_t n, unsigned char* out, size_t expect) {
  if (n < 12) return "is too short for its LZ4 header";
  const uint64_t total = be64(in);
  uint64_t block = be32(in + 8);
  if (total != expect) return "says it decodes to " + std::to_string(total) + " bytes, not " + std::to_string(expect);
  if (block == 0 || block > total) block = total;
  size_t pos = 12;
  for (uint64_t done = 0; done < total;) {
    const size_t b = size_t(std::min<uint64_t>(block, total - done));
    if (n - pos < 4) return "ends inside its LZ4 blocks";
    const uint32_t c = be32(in + pos);
    pos += 4;
    if (c > n - pos) return "has an LZ4 block longer than the chunk";
    if (b > kMaxLz4Block || c > kMaxLz4Block) return "has an LZ4 block larger than LZ4 allows";
    if (c == b) {
      std::memcpy(out + done, in + pos, b);  // stored raw: it did not shrink
    } else if (!lz4_block(in + pos, c, out + done, b)) {
      return "has an LZ4 block that does not decode to its " + std::to_string(b) + " bytes";
    }
    pos += c;
    done += b;
  }
  return "";
}

// The bitshuffle plugin's default block for the element size (bshuf_default_block_size: ~8 KiB
// of elements, a multiple of 8, at least 128).
size_t default_bitshuffle_block(size_t es) { return std::max<size_t>(8192 / es / 8 * 8, 128); }

// Bitshuffled blocks of `block` elements, then one of the rest rounded down to 8, then the last
// count % 8 elements raw. Compressed (lz4), each block is BE32 stored size + an LZ4 block.
std::string bitshuffle_blocks(const unsigned char* in, size_t n, unsigned char* out, size_t expect, size_t es,
                              size_t block, bool lz4) {
  const size_t count = expect / es;
  thread_local std::vector<unsigned char> scratch;
  size_t pos = 0, done = 0;  // elements done
  while (count - done >= 8) {
    const size_t m = count - done >= block ? block : (count - done) / 8 * 8;
    const size_t bytes = m * es;
    const unsigned char* src = in + pos;
    if (lz4) {
      if (n - pos < 4) return "ends inside its bitshuffle blocks";
      const uint32_t c = be32(in + pos);
      pos += 4;
      if (c > n - pos) return "has a bitshuffle block longer than the chunk";
      if (bytes > kMaxLz4Block || c > kMaxLz4Block) return "has a bitshuffle block larger than LZ4 allows";
      scratch.resize(std::max(scratch.size(), bytes));
      if (!lz4_block(in + pos, c, scratch.data(), bytes))
        return "has a bitshuffle block that does not decode to its " + std::to_string(bytes) + " bytes";
      src = scratch.data();
      pos += c;
    } else {
      if (n - pos < bytes) return "ends inside its bitshuffle blocks";
      pos += bytes;
    }
    bitunshuffle_block(src, out + done * es, m, es);
    done += m;
  }
  const size_t rest = expect - done * es;
  if (n - pos < rest) return "ends before its last " + std::to_string(rest) + " unshuffled bytes";
  std::memcpy(out + done * es, in + pos, rest);
  return "";
}

std::string bitshuffle(const Hdf5Filter& f, const unsigned char* in, size_t n, unsigned char* out, size_t expect,
                       size_t es) {
  if (!f.lz4) {
    if (n != expect) return "has " + std::to_string(n) + " bitshuffled bytes, not " + std::to_string(expect);
    return bitshuffle_blocks(in, n, out, expect, es, f.block ? f.block : default_bitshuffle_block(es), false);
  }
  if (n < 12) return "is too short for its bitshuffle header";
  const uint64_t total = be64(in);
  const uint32_t block_bytes = be32(in + 8);
  if (total != expect) return "says it decodes to " + std::to_string(total) + " bytes, not " + std::to_string(expect);
  const size_t block = block_bytes / es;
  if (block == 0 || block % 8 || block_bytes % es) return "has a bitshuffle block size that is not a multiple of 8";
  return bitshuffle_blocks(in + 12, n - 12, out, expect, es, block, true);
}

struct DCtxDeleter {
  void operator()(ZSTD_DCtx* c) const { ZSTD_freeDCtx(c); }
};

std::string unzstd(const unsigned char* in, size_t n, unsigned char* out, size_t expect) {
  thread_local std::unique_ptr<ZSTD_DCtx, DCtxDeleter> ctx(ZSTD_createDCtx());
  const size_t r = ZSTD_decompressDCtx(ctx.get(), out, expect, in, n);
  if (ZSTD_isError(r) || r != expect) return "does not decompress (zstd) to its " + std::to_string(expect) + " bytes";
  return "";
}

}  // namespace

uint64_t transpose_bits_8x8(uint64_t x) {
  // Three delta swaps exchange bit (row r, column c) with (c, r), row = byte, column = bit:
  // first within 2x2 blocks, then 4x4 blocks of 2x2, then the 8x8 matrix of 4x4 blocks.
  uint64_t t = (x ^ (x >> 7)) & 0x00AA00AA00AA00AAull;
  x ^= t ^ (t << 7);
  t = (x ^ (x >> 14)) & 0x0000CCCC0000CCCCull;
  x ^= t ^ (t << 14);
  t = (x ^ (x >> 28)) & 0x00000000F0F0F0F0ull;
  x ^= t ^ (t << 28);
  return x;
}

void bitunshuffle_block(const unsigned char* in, unsigned char* out, size_t count, size_t es) {
  const size_t rows = count / 8;  // bytes per bit row: one bit per element
  for (size_t g = 0; g < rows; ++g)
    for (size_t j = 0; j < es; ++j) {
      uint64_t x = 0;  // byte b: bit b of byte j of elements 8g .. 8g + 7
      for (size_t b = 0; b < 8; ++b) x |= uint64_t(in[(8 * j + b) * rows + g]) << (8 * b);
      x = transpose_bits_8x8(x);  // byte e: byte j of element 8g + e
      for (size_t e = 0; e < 8; ++e) out[(8 * g + e) * es + j] = uint8_t(x >> (8 * e));
    }
}

std::optional<Hdf5Filter> hdf5_filter_for(int id, const char* name, const unsigned* cd, size_t ncd, size_t elem_size,
                                          std::string* why_not) {
  Hdf5Filter f;
  switch (id) {
    case H5Z_FILTER_DEFLATE:
      return Hdf5Filter{Hdf5FilterKind::kDeflate};
    case H5Z_FILTER_SHUFFLE:
      return Hdf5Filter{Hdf5FilterKind::kShuffle};
    case H5Z_FILTER_FLETCHER32:
      return Hdf5Filter{Hdf5FilterKind::kFletcher32};
    case kFilterLz4:
      return Hdf5Filter{Hdf5FilterKind::kLz4};
    case kFilterZstd:
      return Hdf5Filter{Hdf5FilterKind::kZstd};
    case kFilterBitshuffle:
      if (ncd < 3 || cd[2] != elem_size) {
        *why_not = "bitshuffle's parameters do not name the element size";
        return std::nullopt;
      }
      if (ncd > 4 && cd[4] != 0 && cd[4] != kBitshuffleLz4) {
        *why_not = "bitshuffle with compression " + std::to_string(cd[4]) + " is decoded by libhdf5 only";
        return std::nullopt;
      }
      f.kind = Hdf5FilterKind::kBitshuffle;
      f.block = ncd > 3 ? cd[3] : 0;
      f.lz4 = ncd > 4 && cd[4] == kBitshuffleLz4;
      if (f.block % 8) {
        *why_not = "bitshuffle's block size is not a multiple of 8";
        return std::nullopt;
      }
      return f;
    default:
      *why_not = std::string("filter ") +
                 (*name ? std::string(name) + " (" + std::to_string(id) + ")" : std::to_string(id)) +
                 " is decoded by libhdf5 only";
      return std::nullopt;
  }
}

std::string undo_hdf5_filter(const Hdf5Filter& f, const unsigned char* in, size_t* n, std::vector<unsigned char>& out,
                             size_t elem_size, size_t expect, bool* in_place) {
  *in_place = f.kind == Hdf5FilterKind::kFletcher32;
  if (*in_place) return check_fletcher32(in, n);
  if (f.kind == Hdf5FilterKind::kShuffle && *n != expect)
    return "has " + std::to_string(*n) + " bytes where its filters need " + std::to_string(expect);
  out.resize(expect);
  std::string what;
  switch (f.kind) {
    case Hdf5FilterKind::kDeflate:
      what = inflate(in, *n, out.data(), expect);
      break;
    case Hdf5FilterKind::kShuffle:
      unshuffle(in, out.data(), expect, elem_size);
      break;
    case Hdf5FilterKind::kLz4:
      what = lz4_frames(in, *n, out.data(), expect);
      break;
    case Hdf5FilterKind::kBitshuffle:
      what = bitshuffle(f, in, *n, out.data(), expect, elem_size);
      break;
    case Hdf5FilterKind::kZstd:
      what = unzstd(in, *n, out.data(), expect);
      break;
    case Hdf5FilterKind::kFletcher32:
      break;
  }
  *n = expect;
  return what;
}

}  // namespace sokudo
