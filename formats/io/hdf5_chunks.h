// Hdf5DirectChunks: reads slabs of a chunked HDF5 dataset by fetching each chunk's stored bytes
// (H5Dread_chunk, not libhdf5's filter pipeline or chunk cache) and undoing its filters on the TBB
// worker pool (formats/io/hdf5_filters.h: deflate with libdeflate, shuffle, fletcher32, and the
// lz4, bitshuffle and zstd plugins' formats, which libhdf5 can read only with a plugin installed).
// libhdf5 runs its filters on the calling thread one chunk at a time; this runs them on every
// core, and the slab is byte-identical to H5Dread's.
//
// Only datasets whose every filter is one of those, of integer or float elements, take this
// path: make() says why not otherwise and the reader keeps H5Dread. Unallocated chunks read as the
// dataset's fill value, as with H5Dread. libhdf5 is only called from the thread calling read_box.
#pragma once

#include <hdf5.h>

#include <array>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "formats/archive/status.h"
#include "formats/io/hdf5_filters.h"

namespace sokudo {

struct Hdf5ChunkLayout {
  int rank = 3;          // 3: (z, y, x); 4: (t, z, y, x)
  hsize_t dims[4] = {};  // dataset extent, C order
  hsize_t chunk[4] = {1, 1, 1, 1};
  size_t elem_size = 1;
  bool big_endian = false;  // stored order; slabs are delivered in native (little-endian) order
};

class Hdf5DirectChunks {
 public:
  // The direct path for dataset `dset` (creation properties `dcpl`, memory type `memtype` for the
  // fill value), or null with `why_not` saying which filter or type keeps it on H5Dread.
  static std::unique_ptr<Hdf5DirectChunks> make(hid_t dset, hid_t dcpl, hid_t memtype, const Hdf5ChunkLayout& layout,
                                                std::string& why_not);
  ~Hdf5DirectChunks();

  // Slices [z0, z0 + nz), rows [y0, y0 + ny) of time step t into dst (x fastest, ny rows per
  // slice), as H5Dread would deliver them. `where` names the file and dataset in errors.
  // Columns [x0, x0 + nx) only when nx > 0 (dst then holds nx elements per row).
  Status read_box(hid_t dset, uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, void* dst,
                  const std::string& where, uint64_t x0 = 0, uint64_t nx = 0);
  // Keeps up to n decoded chunks between reads (0: none), the oldest dropped first, so the bands
  // that meet one chunk decode it once (tools/volume_tiles.cpp reads the bands inside a chunk
  // row one after another).
  void set_cache_chunks(size_t n);
  // True when that box meets no allocated chunk and the fill value is zero bytes: it reads as
  // zeros. The allocated chunks are listed once (H5Dget_chunk_info); with more than
  // kMaxListedChunks of them (listing by index is quadratic in HDF5 1.10) it always says false.
  bool box_is_zero(hid_t dset, uint32_t t, uint64_t z0, uint64_t nz, uint64_t y0, uint64_t ny, uint64_t x0,
                   uint64_t nx);
  static constexpr hsize_t kMaxListedChunks = 16384;
  // True when the fill value is zero and under half of the chunks are allocated (and listable).
  bool mostly_unallocated(hid_t dset);

 private:
  struct Chunk;
  struct Box {  // time step t, slices [z0, z0 + nz), rows [y0, y0 + ny), columns [x0, x0 + nx)
    uint32_t t;
    uint64_t z0, nz, y0, ny, x0, nx;
  };
  Hdf5DirectChunks() = default;
  Status fetch(hid_t dset, const hsize_t offset[4], Chunk& c, const std::string& where) const;
  Status decode(Chunk& c, std::vector<unsigned char>& out, std::vector<unsigned char>& tmp,
                const std::string& where) const;
  void place(const Chunk& c, const unsigned char* data, const Box& b, unsigned char* dst) const;
  std::vector<hsize_t> chunks_meeting(const Box& b) const;
  Status decode_and_place(const Box& b, size_t n, const std::vector<const std::vector<unsigned char>*>& cached,
                          unsigned char* out, const std::string& where);

  Hdf5ChunkLayout L_;
  std::vector<Hdf5Filter> filters_;  // pipeline order (as written); decoding runs it backwards
  size_t chunk_bytes_ = 0;
  std::vector<unsigned char> fill_;  // one element, native order
  std::vector<Chunk> batch_;
  using ChunkKey = std::array<hsize_t, 4>;                // first element (t, z, y, x)
  std::vector<std::vector<unsigned char>> decoded_;       // per batch slot, when chunks are kept
  std::map<ChunkKey, std::vector<unsigned char>> cache_;  // decoded chunks; empty: unallocated (fill)
  std::deque<ChunkKey> order_;                            // cache_ keys, oldest first
  size_t cache_limit_ = 0;
  void list_allocated(hid_t dset);
  int listed_ = 0;  // 0 not yet, 1 listed, -1 not listable
  hsize_t allocated_ = 0;
  std::set<std::array<hsize_t, 4>> allocated_chunks_;  // (t, z, y, x) chunk indices
};

}  // namespace sokudo
