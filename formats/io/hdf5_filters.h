// Private to formats/io/: the HDF5 filters the direct chunk path (hdf5_chunks.h) undoes itself,
// on the worker pool, instead of libhdf5's one-thread pipeline:
//   deflate (1)        zlib stream, inflated with libdeflate
//   shuffle (2)        byte k of element i stored at k * count + i
//   fletcher32 (3)     a checksum of the filtered bytes, appended (both byte orders libhdf5 takes)
//   lz4 (32004)        the HDF5 LZ4 plugin's framing: BE64 decoded size, BE32 block size, then per
//                      block BE32 stored size + an LZ4 block (stored raw when it did not shrink)
//   bitshuffle (32008) the bitshuffle plugin (Dectris Eiger and most X-ray detector files),
//                      alone or with lz4: blocks of elements whose bits are transposed, bit b of
//                      byte j of element e stored in bit row 8j + b at bit e; the elements after
//                      the last multiple of 8 stay raw. With lz4: BE64 decoded size, BE32 block
//                      bytes, then per block BE32 stored size + an LZ4 block.
//   zstd (32015)       one Zstandard frame
// Every decoder checks each length against the bytes present and the size it must produce; a
// chunk that breaks one is a "what" for the caller's "damaged chunk" error, never a read past a
// buffer. Filters not listed stay with libhdf5 (H5Dread).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace sokudo {

enum class Hdf5FilterKind : uint8_t { kDeflate, kShuffle, kFletcher32, kLz4, kBitshuffle, kZstd };

struct Hdf5Filter {
  Hdf5FilterKind kind = Hdf5FilterKind::kDeflate;
  uint32_t block = 0;  // bitshuffle: elements per block (0: the plugin's default for the size)
  bool lz4 = false;    // bitshuffle: blocks are LZ4-compressed
};

// The filter with HDF5 id `id` (named `name` in the file, or "") and client data cd[0, ncd) for
// elements of elem_size bytes, or nothing (with *why_not) when the direct path does not decode it.
std::optional<Hdf5Filter> hdf5_filter_for(int id, const char* name, const unsigned* cd, size_t ncd, size_t elem_size,
                                          std::string* why_not);

// Undoes filter f on [in, in + n): the result goes to out (resized as needed; never aliasing
// in) and *n becomes its size. Fletcher-32 only checks and shortens *n, leaving out untouched
// and returning with *in_place set. `expect` is the chunk's decoded size. Returns "" or what is
// wrong with the chunk ("does not inflate to its N bytes").
std::string undo_hdf5_filter(const Hdf5Filter& f, const unsigned char* in, size_t* n, std::vector<unsigned char>& out,
                             size_t elem_size, size_t expect, bool* in_place);

// Exposed for tests: the 8x8 bit-matrix transpose (byte k bit e <-> byte e bit k) and the
// bitshuffle inverse of one block of `count` elements (a multiple of 8).
uint64_t transpose_bits_8x8(uint64_t x);
void bitunshuffle_block(const unsigned char* in, unsigned char* out, size_t count, size_t elem_size);

}  // namespace sokudo
