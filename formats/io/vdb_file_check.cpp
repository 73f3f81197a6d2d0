// Pre-validation of OpenVDB files (file versions 222..224, what libopenvdb 10 writes).
//
// libopenvdb trusts a file's lengths, counts and masks: a string length or metadata size is
// allocated before its bytes are read, a value read past the end of the file is used
// uninitialised, and a tree node is allocated for every child the file claims whether or not
// its bytes follow. A 395-byte file made it build a 2.9 GB string
// (tests/fuzz/vdb/oom-grid-offset-past-the-end.vdb); a 614-byte file with one changed child
// count made it build ~10,700 internal nodes, 2.9 GB (tests/fuzz/vdb/oom-root-child-count.vdb).
// Before io::File sees the file, this walks the bytes the way libopenvdb's read functions do
// (the inline code in the installed headers) and refuses anything the file cannot back:
//
//   header      magic u64, version u32, library major/minor u32 x2, has-offsets u8, uuid [36]
//   metadata    count u32, then per entry: name, type name, value (each u32 length + bytes);
//               libopenvdb reads the value of a registered fixed-size type (bool .. mat4d) by
//               the type's size, so the length must be that size, and "__delayedload" values
//               by their own layout (delayed_load() below)
//   grids       count u32, then per grid a descriptor: name, type name (a "_HalfFloat" suffix
//               says values are stored as 16-bit halves; libopenvdb reads them so by the grid's
//               bool metadata "is_saved_as_half_float", which must agree), instance parent name,
//               and the grid, block and end positions (u64 x3). At the grid position:
//   grid        compression flags u32 (io/Compression.h COMPRESS_*), metadata, transform:
//               map type name, then the map's read() (math/Maps.h): AffineMap and UnitaryMap a
//               4x4 double matrix (128 bytes), ScaleMap and UniformScaleMap five Vec3d (120),
//               TranslationMap one Vec3d (24), ScaleTranslateMap and UniformScaleTranslateMap six
//               Vec3d (144), NonlinearFrustumMap a BBoxd, taper and depth (64) then a second map
//               (type name + map). Any other type name is refused (libopenvdb would too).
//   topology    (Tree.h, RootNode.h) buffer count i32, background value, tile count u32, child
//               count u32; tiles (origin i32 x3, value, active u8); children (origin i32 x3, then
//               the node). An internal node (InternalNode.h; 32^3 below the root, 16^3 below
//               that) is its child mask, its value mask, its values as io::readCompressedValues
//               reads them, then each child in mask order; a leaf (LeafNode.h, 8^3) is its value
//               mask. The topology must end exactly at the block position.
//   buffers     per leaf in the same order: value mask, then readCompressedValues of 512 values.
//   values      (io::readCompressedValues) a metadata byte 0..6; one or two inactive values for
//               2, 4 and 5; a selection mask for 3, 4 and 5; then the values - with active-mask
//               compression and metadata != 6 only the active ones - either raw, or with zip or
//               blosc an i64 size prefix: > 0 that many compressed bytes, <= 0 minus the raw size.
//
// The rule: every node libopenvdb will allocate must be backed by at least its serialized
// minimum inside the grid's own byte range (topology: grid position .. block position, buffers:
// block position .. end position). A count is checked against the bytes left before a single
// node is walked, and the walk then reads every mask and skips every value payload by its stated
// size. A node's serialized minimum is 8,193 bytes for a 32^3 node (two masks and a metadata
// byte) against ~270 KB of memory, 1,025 bytes for a 16^3 node against ~34 KB, and 129 bytes
// (topology and buffer masks, metadata byte) for a leaf against ~2.2 KB (float) or ~4.2 KB
// (double) once its values are loaded; so the tree's node memory stays under 34 times the bytes
// of the grid. No cap from the grid's active box is applied: one active root tile (17 bytes)
// widens that box to 4096^3 voxels, so it bounds nothing a hostile file could not widen, and a
// fixed cap of a few GiB would refuse valid grids (the leaves of a dense 1024^3 float fog alone
// take 4.3 GB).
//
// Besides the counts, the walk refuses what makes libopenvdb misbehave rather than allocate:
// root origins beyond +-2^29 voxels (its int arithmetic on boxes overflows near 2^30), root
// tiles and children out of the sorted order the writer uses (a repeated child origin
// leaks the node it replaces, and buffers are read back in sorted order), origins not on the
// 4096-voxel root grid, a tile's active flag other than 0 or 1 (read into a bool), metadata
// bytes above 6 or other than 6 without active-mask compression (libopenvdb's seek and read
// paths would then disagree on the layout), a raw size prefix that is not the node's size, a
// compressed payload larger than the writer ever stores (the raw size plus blosc's 16-byte
// header), a blosc header whose sizes do not match its prefix and node (libblosc trusts them),
// and internal-node tile values that do not decompress to the node's size (libopenvdb would
// throw from InternalNode::readTopology and leak the node).
// Files of other versions (libopenvdb reads on after a warning) and files without grid offsets
// (written as a stream; their grids follow each other unindexed) are refused as unsupported.
// Not walked: the trees of grids of other value types (sokudo refuses them by their metadata
// before reading a tree), and the per-leaf entries of the delayed-load metadata beyond their
// sizes (libopenvdb only seeks by them when it loads lazily, which formats/io/vdb_reader.cpp does
// not).
#include "formats/io/vdb_file_check.h"

#include <blosc.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <vector>

namespace sokudo {

namespace {

constexpr uint32_t kCompressZip = 0x1;
constexpr uint32_t kCompressActiveMask = 0x2;
constexpr uint32_t kCompressBlosc = 0x4;
constexpr int8_t kNoMaskAndAllVals = 6;  // io/Compression.h: the last metadata value

// The standard 5-4-3 tree below the root: log2 of each node's side, level 2 under the root.
constexpr int kLog2Dim[3] = {3, 4, 5};
constexpr uint32_t kRootChildSide = 1u << (5 + 4 + 3);
// Index coordinates stay within +-2^29: libopenvdb adds and subtracts them in int (CoordBBox
// splitting in copyToDense, dim()), which overflows for boxes near +-2^30.
constexpr int32_t kMaxIndex = 1 << 29;
// Serialized minimum of a node: internal nodes two masks and a metadata byte, a leaf's
// topology its value mask.
constexpr uint64_t mask_bytes(int level) { return (uint64_t(1) << (3 * kLog2Dim[level])) / 8; }
constexpr uint64_t min_node_bytes(int level) { return level == 0 ? mask_bytes(0) : 2 * mask_bytes(level) + 1; }
// Memory of a node (sizeof-like: the table of 8-byte child-or-value unions and both masks for
// an internal node; the loaded value buffer and mask for a leaf), and of a root map entry.
uint64_t node_memory(int level, uint64_t value_size) {
  const uint64_t n = uint64_t(1) << (3 * kLog2Dim[level]);
  return level == 0 ? n * value_size + mask_bytes(0) + 32 : n * 8 + 2 * mask_bytes(level) + 32;
}
constexpr uint64_t kRootEntryMemory = 64;

std::string memory_text(uint64_t bytes) {
  char s[32];
  if (bytes >= 1000000000) {
    std::snprintf(s, sizeof s, "%.1f GB", double(bytes) / 1e9);
  } else {
    std::snprintf(s, sizeof s, "%.1f MB", double(bytes) / 1e6);
  }
  return s;
}

uint64_t popcount(const std::vector<uint64_t>& words) {
  uint64_t n = 0;
  for (uint64_t w : words) n += uint64_t(std::popcount(w));
  return n;
}

// What a float or double grid being walked needs to know.
struct GridWalk {
  std::string label;  // "grid 0 'density'"
  uint32_t compression = 0;
  uint64_t value_size = 4;  // in memory and for background, tile and inactive values
  uint64_t data_size = 4;   // per stored voxel value: 2 when saved as half floats
  bool half = false;
  std::vector<uint16_t> leaf_active;  // active voxels of each leaf, in file order
  uint64_t nodes[3] = {};             // leaves, 16^3 nodes, 32^3 nodes
  uint64_t memory = 0;
};

class Walker {
 public:
  Walker(std::FILE* f, std::string path, uint64_t file_size)
      : f_(f), path_(std::move(path)), file_size_(file_size), end_(file_size), region_("the file") {}

  Status fail(const std::string& why) const {
    return error(ErrorCode::kFormat, path_ + ": not a valid OpenVDB file: " + why);
  }
  uint64_t pos() const { return pos_; }
  uint64_t left() const { return end_ - std::min(pos_, end_); }
  // Reads and skips stay inside [pos, end); `region` names the range for messages.
  void set_region(uint64_t end, std::string region) {
    end_ = std::min(end, file_size_);
    region_ = std::move(region);
  }
  Status past_end(const std::string& what, uint64_t n) const {
    if (end_ == file_size_) {
      return fail("the file ends inside the " + what + " at byte " + std::to_string(pos_) + " (" +
                  std::to_string(file_size_) + " bytes)");
    }
    return fail(what + " of " + std::to_string(n) + " bytes at byte " + std::to_string(pos_) +
                " runs past the end of " + region_ + " (byte " + std::to_string(end_) + ")");
  }
  Status read(void* dst, uint64_t n, const std::string& what) {
    if (n > left()) return past_end(what, n);
    if (std::fread(dst, 1, size_t(n), f_) != n)
      return fail("cannot read the " + what + " at byte " + std::to_string(pos_));
    pos_ += n;
    return Status::ok();
  }
  Status seek(uint64_t to) {
    if (to > file_size_ || to > uint64_t(std::numeric_limits<long>::max()) || std::fseek(f_, long(to), SEEK_SET) != 0) {
      return fail("cannot seek to byte " + std::to_string(to));
    }
    pos_ = to;
    return Status::ok();
  }
  Status skip(uint64_t n, const std::string& what) {
    if (n > left()) return past_end(what, n);
    return seek(pos_ + n);
  }
  // A u32 length, then that many bytes; the first `keep` of them are returned in `text`.
  Status sized(const std::string& what, std::string* text = nullptr, uint32_t keep = 256) {
    uint32_t n = 0;
    SOKUDO_TRY(read(&n, 4, "length of the " + what));
    if (n > left()) {
      return fail(what + " of " + std::to_string(n) + " bytes at byte " + std::to_string(pos_ - 4) +
                  " runs past the end of the file (" + std::to_string(file_size_) + " bytes)");
    }
    if (text && n <= keep) {
      text->assign(n, '\0');
      return read(text->data(), n, what);
    }
    return seek(pos_ + n);
  }
  // A metadata map. `half`, when given, receives the value of the grid's
  // "is_saved_as_half_float" entry (GridBase::saveFloatAsHalf() reads it; the last entry wins).
  Status metadata(const std::string& where, int* half = nullptr) {
    uint32_t count = 0;
    SOKUDO_TRY(read(&count, 4, "metadata count"));
    if (uint64_t(count) * 12 > left()) {
      return fail(where + " metadata count " + std::to_string(count) + " at byte " + std::to_string(pos_ - 4) +
                  " needs more bytes than the file has left");
    }
    for (uint32_t i = 0; i < count; ++i) {
      std::string name, type;
      SOKUDO_TRY(sized(where + " metadata name", &name, 64));
      SOKUDO_TRY(sized(where + " metadata type name", &type, 64));
      const uint64_t at = pos_;
      uint32_t n = 0;
      SOKUDO_TRY(read(&n, 4, "length of the " + where + " metadata value"));
      if (n > left()) {
        return fail(where + " metadata value of " + std::to_string(n) + " bytes at byte " + std::to_string(at) +
                    " runs past the end of the file (" + std::to_string(file_size_) + " bytes)");
      }
      // Registered fixed-size types are read by their own size (TypedMetadata::readValue), the
      // stated length ignored: a mismatch would shift every later field.
      const uint32_t fixed = fixed_metadata_size(type);
      if (fixed && n != fixed) {
        return fail(where + " metadata '" + name.substr(0, 64) + "' at byte " + std::to_string(at) + " is a " + type +
                    " (" + std::to_string(fixed) + " bytes) stated as " + std::to_string(n) + " bytes");
      }
      if (type == "__delayedload") {
        SOKUDO_TRY(delayed_load(where, n));
        continue;
      }
      if (!half || name != "is_saved_as_half_float") {
        SOKUDO_TRY(seek(pos_ + n));
        continue;
      }
      unsigned char value = 0;
      if (type != "bool" || n != 1) {
        return fail(where + " metadata is_saved_as_half_float at byte " + std::to_string(pos_ - 4) + " is a " +
                    type.substr(0, 64) + " of " + std::to_string(n) + " bytes, not a bool");
      }
      SOKUDO_TRY(read(&value, 1, where + " metadata value"));
      *half = value != 0;
    }
    return Status::ok();
  }

  static uint32_t fixed_metadata_size(const std::string& type) {
    static const std::pair<const char*, uint32_t> sizes[] = {
        {"bool", 1},   {"double", 8}, {"float", 4},  {"int32", 4},  {"int64", 8},  {"vec2i", 8},
        {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12}, {"vec3d", 24}, {"vec4i", 16},
        {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64}, {"mat4d", 128}};
    for (const auto& [name, size] : sizes) {
      if (type == name) return size;
    }
    return 0;
  }

  // io::DelayedLoadMetadata::readValue, `n` stated bytes: a leaf count, then a per-leaf mask
  // (u32 byte count: 0 raw count bytes follow, else that many blosc bytes) and optionally per-leaf
  // i64 compressed sizes (the same, 0xffffffff for none). libopenvdb sizes its vectors by the
  // count and its buffers by the blosc headers: the count is bounded by the leaves the file can
  // hold (64 bytes each at least), the headers must match their byte counts and (up to the
  // writer's padding) the count.
  Status delayed_load(const std::string& where, uint32_t n) {
    if (n == 0) return Status::ok();
    const uint64_t at = pos_, end = pos_ + n;
    const auto bad = [&](const std::string& why) {
      return fail(where + " metadata file_delayed_load at byte " + std::to_string(at) + ": " + why);
    };
    uint32_t count = 0;
    if (n < 8) return bad("shorter than its leaf count and mask size");
    SOKUDO_TRY(read(&count, 4, "delayed-load leaf count"));
    if (uint64_t(count) * mask_bytes(0) > file_size_) {
      return bad(std::to_string(count) + " leaves cannot fit in a file of " + std::to_string(file_size_) + " bytes");
    }
    for (uint64_t element : {uint64_t(1), uint64_t(8)}) {
      uint32_t bytes = 0;
      if (end - std::min(pos_, end) < 4) return bad("ends before its " + std::string(element == 1 ? "mask" : "sizes"));
      SOKUDO_TRY(read(&bytes, 4, "delayed-load block size"));
      if (element == 8 && bytes == 0xffffffffu) break;
      const uint64_t want = bytes ? bytes : count * element;
      if (want > end - std::min(pos_, end))
        return bad("a block of " + std::to_string(want) + " bytes runs past its end");
      if (bytes) {
        unsigned char header[BLOSC_MIN_HEADER_LENGTH] = {};
        size_t nbytes = 0;
        if (bytes < BLOSC_MIN_HEADER_LENGTH) return bad("a blosc block shorter than its header");
        SOKUDO_TRY(read(header, sizeof header, "delayed-load blosc header"));
        // The writer pads short blocks before compressing (points/StreamCompression: up to 128
        // bytes): the header may state a little more than the leaves need, never less.
        if (blosc_cbuffer_validate(header, bytes, &nbytes) != 0 || nbytes < count * element ||
            nbytes > count * element + 256) {
          return bad("a blosc header does not describe its " + std::to_string(bytes) + " bytes and " +
                     std::to_string(count) + " leaves");
        }
        SOKUDO_TRY(seek(pos_ + bytes - sizeof header));
      } else {
        SOKUDO_TRY(seek(pos_ + want));
      }
    }
    if (pos_ > end) return bad("runs past its stated " + std::to_string(n) + " bytes");
    return seek(end);
  }

  // math::Transform::read: the map type name, then the map (a frustum nests a second map).
  Status transform(const std::string& grid, int depth = 0) {
    std::string type;
    const uint64_t at = pos_;
    SOKUDO_TRY(sized(grid + " transform type name", &type, 64));
    uint64_t bytes = 0;
    if (type == "AffineMap" || type == "UnitaryMap") {
      bytes = 16 * 8;
    } else if (type == "ScaleMap" || type == "UniformScaleMap") {
      bytes = 5 * 24;
    } else if (type == "TranslationMap") {
      bytes = 24;
    } else if (type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap") {
      bytes = 6 * 24;
    } else if (type == "NonlinearFrustumMap" && depth < 2) {
      SOKUDO_TRY(skip(48 + 8 + 8, grid + " frustum map"));
      return transform(grid, depth + 1);
    } else {
      return fail(grid + " has an unknown transform map type '" + type.substr(0, 64) + "' at byte " +
                  std::to_string(at) +
                  " (known: AffineMap, UnitaryMap, ScaleMap, UniformScaleMap, TranslationMap, ScaleTranslateMap, "
                  "UniformScaleTranslateMap, NonlinearFrustumMap)");
    }
    return skip(bytes, grid + " " + type);
  }

  // io::readCompressedValues for a node of `count` values with `active` of them active. With
  // `decompress` a zip or blosc payload is decompressed here as libopenvdb will (it must give
  // exactly the node's bytes); otherwise only a blosc header is checked against its size prefix.
  Status values(const GridWalk& g, uint64_t count, uint64_t active, const std::string& what, bool decompress) {
    const uint64_t at = pos_;
    int8_t meta = kNoMaskAndAllVals;
    SOKUDO_TRY(read(&meta, 1, what + " compression byte"));
    const bool mask_compressed = g.compression & kCompressActiveMask;
    if (meta < 0 || meta > kNoMaskAndAllVals || (!mask_compressed && meta != kNoMaskAndAllVals)) {
      return fail(g.label + ": " + what + " at byte " + std::to_string(at) + " has compression byte " +
                  std::to_string(meta) +
                  (mask_compressed ? " (0..6 are defined)" : " (6 without active-mask compression)"));
    }
    uint64_t extra = 0;
    if (meta == 2 || meta == 4) extra = g.value_size;  // one inactive value
    if (meta == 5) extra = 2 * g.value_size;           // two inactive values
    if (meta >= 3 && meta <= 5) extra += count / 8;    // selection mask
    SOKUDO_TRY(skip(extra, what + " inactive values"));
    const uint64_t n = (mask_compressed && meta != kNoMaskAndAllVals) ? active : count;
    if (g.half && n == 0) return Status::ok();  // io::HalfReader reads nothing for no values
    const uint64_t raw = n * g.data_size;
    if (!(g.compression & (kCompressZip | kCompressBlosc))) return skip(raw, what);
    int64_t stated = 0;
    SOKUDO_TRY(read(&stated, 8, what + " size"));
    if (stated <= 0) {
      if (stated == std::numeric_limits<int64_t>::min() || uint64_t(-stated) != raw) {
        return fail(g.label + ": " + what + " at byte " + std::to_string(pos_ - 8) + " states " +
                    std::to_string(stated == std::numeric_limits<int64_t>::min() ? 0 : -stated) +
                    " uncompressed bytes; the node stores " + std::to_string(raw));
      }
      return skip(raw, what);
    }
    const uint64_t payload = uint64_t(stated), payload_at = pos_;
    const bool blosc = g.compression & kCompressBlosc;  // libopenvdb tries blosc before zip
    if (payload > raw + BLOSC_MAX_OVERHEAD) {
      return fail(g.label + ": " + what + " at byte " + std::to_string(pos_ - 8) + " states " +
                  std::to_string(payload) + " compressed bytes for " + std::to_string(raw) +
                  " bytes of values (the writer stores at most " + std::to_string(raw + BLOSC_MAX_OVERHEAD) + ")");
    }
    if (!decompress && !blosc) return skip(payload, what + " (compressed)");
    std::vector<unsigned char> in(decompress ? payload : std::min<uint64_t>(payload, BLOSC_MIN_HEADER_LENGTH));
    SOKUDO_TRY(read(in.data(), in.size(), what + " (compressed)"));
    const auto corrupt = [&](const char* why) {
      return fail(g.label + ": " + what + " at byte " + std::to_string(payload_at) + ": " + why);
    };
    size_t nbytes = 0;
    // blosc_decompress_ctx trusts the header's own sizes: they must match the prefix and the node.
    if (blosc && (in.size() < BLOSC_MIN_HEADER_LENGTH || blosc_cbuffer_validate(in.data(), payload, &nbytes) != 0 ||
                  nbytes != raw)) {
      return corrupt("the blosc header does not describe this payload and node");
    }
    if (!decompress) return skip(payload - in.size(), what + " (compressed)");
    std::vector<unsigned char> out(raw);
    if (blosc) {
      if (blosc_decompress_ctx(in.data(), out.data(), raw, 1) != int64_t(raw)) {
        return corrupt("blosc data does not decompress to the node's values");
      }
    } else {
      uLongf unzipped = uLongf(raw);
      uncompress(out.data(), &unzipped, in.data(), uLong(payload));  // libopenvdb checks only the size
      if (unzipped != raw) return corrupt("zip data does not decompress to the node's values");
    }
    return Status::ok();
  }

  // An internal node of `level` (2: 32^3 under the root, 1: 16^3) and everything below it.
  Status internal(GridWalk& g, int level) {
    const uint64_t words = mask_bytes(level) / 8, at = pos_;
    std::vector<uint64_t> child(words), value(words);
    const std::string node = std::to_string(1 << kLog2Dim[level]) + "^3 node";
    SOKUDO_TRY(read(child.data(), words * 8, node + " child mask"));
    SOKUDO_TRY(read(value.data(), words * 8, node + " value mask"));
    // A failure decompressing these would throw out of InternalNode::readTopology before the
    // node is linked into its parent, leaking it: they are decompressed here first.
    SOKUDO_TRY(values(g, words * 64, popcount(value), node + " tile values", /*decompress=*/true));
    g.nodes[level] += 1;
    g.memory += node_memory(level, g.value_size);
    const uint64_t children = popcount(child);
    if (children * min_node_bytes(level - 1) > left()) {
      return fail(g.label + ": the " + node + " at byte " + std::to_string(at) + " has " + std::to_string(children) +
                  " child bits set; they need at least " + std::to_string(children * min_node_bytes(level - 1)) +
                  " bytes (" + memory_text(children * node_memory(level - 1, g.value_size)) +
                  " of nodes) but the topology has " + std::to_string(left()) + " bytes left");
    }
    for (uint64_t w = 0; w < words; ++w) {
      for (uint64_t bits = child[w]; bits; bits &= bits - 1) {
        if (level > 1) {
          SOKUDO_TRY(internal(g, level - 1));
          continue;
        }
        uint64_t mask[8];
        SOKUDO_TRY(read(mask, sizeof mask, "leaf value mask"));
        uint64_t on = 0;
        for (uint64_t m : mask) on += uint64_t(std::popcount(m));
        g.leaf_active.push_back(uint16_t(on));
        g.nodes[0] += 1;
        g.memory += node_memory(0, g.value_size);
      }
    }
    return Status::ok();
  }

  // RootNode::readTopology (current format) and what follows it.
  Status root(GridWalk& g) {
    int32_t buffer_count = 0;
    SOKUDO_TRY(read(&buffer_count, 4, "tree buffer count"));
    std::vector<unsigned char> background(g.value_size);
    SOKUDO_TRY(read(background.data(), g.value_size, "root background"));
    uint32_t counts[2] = {};  // tiles, children
    const uint64_t at = pos_;
    SOKUDO_TRY(read(counts, sizeof counts, "root tile and child counts"));
    const uint64_t tile_bytes = 12 + g.value_size + 1, child_bytes = 12 + min_node_bytes(2);
    const uint64_t need = counts[0] * tile_bytes + counts[1] * child_bytes;
    if (need > left()) {
      return fail(g.label + ": the root at byte " + std::to_string(at) + " claims " + std::to_string(counts[0]) +
                  " tiles and " + std::to_string(counts[1]) + " child nodes; they need at least " +
                  std::to_string(need) + " bytes (" +
                  memory_text(counts[0] * kRootEntryMemory + counts[1] * node_memory(2, g.value_size)) +
                  " of nodes) but the topology has " + std::to_string(left()) + " bytes left");
    }
    std::vector<unsigned char> tile(tile_bytes);
    for (int list = 0; list < 2; ++list) {
      int32_t prev[3] = {};
      for (uint32_t i = 0; i < counts[list]; ++i) {
        const uint64_t origin_at = pos_;
        int32_t c[3];
        SOKUDO_TRY(read(c, sizeof c, list ? "root child origin" : "root tile"));
        const char* kind = list ? "child" : "tile";
        for (int32_t v : c) {
          if (v < -kMaxIndex || v > kMaxIndex - int32_t(kRootChildSide)) {
            return fail(g.label + ": root " + kind + " origin " + std::to_string(c[0]) + "," + std::to_string(c[1]) +
                        "," + std::to_string(c[2]) + " at byte " + std::to_string(origin_at) +
                        " lies beyond +-2^29 voxels");
          }
          if (uint32_t(v) % kRootChildSide != 0) {
            return fail(g.label + ": root " + kind + " origin " + std::to_string(c[0]) + "," + std::to_string(c[1]) +
                        "," + std::to_string(c[2]) + " at byte " + std::to_string(origin_at) +
                        " is not a multiple of " + std::to_string(kRootChildSide));
          }
        }
        if (i > 0 && !std::lexicographical_compare(prev, prev + 3, c, c + 3)) {
          return fail(g.label + ": root " + kind + " origins at byte " + std::to_string(origin_at) +
                      " are repeated or out of order (the writer stores them sorted)");
        }
        std::copy(c, c + 3, prev);
        g.memory += kRootEntryMemory;
        if (list == 1) {
          SOKUDO_TRY(internal(g, 2));
          continue;
        }
        SOKUDO_TRY(read(tile.data(), g.value_size + 1, "root tile"));
        if (tile[g.value_size] > 1) {
          return fail(g.label + ": root tile at byte " + std::to_string(origin_at) + " has active flag " +
                      std::to_string(tile[g.value_size]) + " (0 or 1)");
        }
      }
    }
    return Status::ok();
  }

  // A float or double grid from its grid position (after the compression flags and metadata
  // walk, the transform) through its topology and leaf buffers.
  Status tree(GridWalk& g, uint64_t block, uint64_t end) {
    set_region(block, "the topology of " + g.label);
    SOKUDO_TRY(root(g));
    if (pos_ != block) {
      return fail(g.label + ": the topology ends at byte " + std::to_string(pos_) + ", not at the block position " +
                  std::to_string(block) + " the grid descriptor states");
    }
    set_region(end, "the leaf buffers of " + g.label);
    for (size_t i = 0; i < g.leaf_active.size(); ++i) {
      SOKUDO_TRY(skip(mask_bytes(0), "leaf buffer value mask"));
      SOKUDO_TRY(values(g, 512, g.leaf_active[i], "leaf " + std::to_string(i) + " values", /*decompress=*/false));
    }
    assert(g.memory <= 34 * (end - first_grid_byte_) + kRootEntryMemory * 2);
    set_region(file_size_, "the file");
    return Status::ok();
  }

  uint64_t first_grid_byte_ = 0;

 private:
  std::FILE* f_;
  std::string path_;
  uint64_t file_size_, end_, pos_ = 0;
  std::string region_;
};

}  // namespace

Status check_vdb_file(const std::string& path, uint64_t file_size) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return error(ErrorCode::kIo, path + ": cannot open: " + std::strerror(errno));
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(f, std::fclose);
  Walker w(f, path, file_size);

  unsigned char magic[8];
  uint32_t version = 0, library[2];
  unsigned char has_offsets = 0;
  char uuid[36];
  SOKUDO_TRY(w.read(magic, 8, "header"));
  SOKUDO_TRY(w.read(&version, 4, "header"));
  // libopenvdb only warns about a version it does not know and reads on, trusting the lengths
  // (a 174-byte file with version 167772384 made it build a 3.5 GB string); older layouts differ
  // in ways this walk does not follow.
  if (version < 222 || version > 224) {
    return error(ErrorCode::kUnsupported, path + ": OpenVDB file version " + std::to_string(version) +
                                              " is not read (versions 222..224, OpenVDB 2.0 to 10, are)");
  }
  SOKUDO_TRY(w.read(library, 8, "header"));
  SOKUDO_TRY(w.read(&has_offsets, 1, "header"));
  if (!has_offsets) {
    return error(ErrorCode::kUnsupported, path +
                                              ": OpenVDB file without grid offsets (written as a stream) is not "
                                              "read");
  }
  SOKUDO_TRY(w.read(uuid, 36, "header"));
  // libopenvdb parses the uuid as text (operator>> of boost::uuids::uuid): anything but the
  // canonical 8-4-4-4-12 hex form leaves its stream failed, and every later length it reads is
  // then uninitialised memory (a fuzz find: 1.6 GB strings from a 3.6 KB file).
  for (int i = 0; i < 36; ++i) {
    const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    if (dash ? uuid[i] != '-' : !std::isxdigit(static_cast<unsigned char>(uuid[i]))) {
      return w.fail("the header's uuid is not 36 characters of the form 8-4-4-4-12 hex digits");
    }
  }
  SOKUDO_TRY(w.metadata("file"));
  uint32_t grids = 0;
  SOKUDO_TRY(w.read(&grids, 4, "grid count"));
  std::map<std::string, std::string> walked;  // unique name -> type of every float grid whose tree was walked
  for (uint32_t i = 0; i < grids; ++i) {
    const std::string grid = "grid " + std::to_string(i);
    std::string name, type;
    SOKUDO_TRY(w.sized(grid + " name", &name));
    SOKUDO_TRY(w.sized(grid + " type name", &type));
    std::string parent;  // an instance shares the tree of the grid of this (unique) name
    SOKUDO_TRY(w.sized(grid + " instance parent name", &parent, 1u << 16));
    uint64_t offsets[3];  // grid, block and end positions
    SOKUDO_TRY(w.read(offsets, sizeof offsets, "grid descriptor"));
    // An instance has no tree of its own: libopenvdb writes its block position as 0.
    if (!parent.empty() && offsets[1] == 0) offsets[1] = offsets[0];
    if (offsets[0] < w.pos() || offsets[0] > offsets[1] || offsets[1] > offsets[2] || offsets[2] > file_size) {
      return w.fail(grid + " offsets " + std::to_string(offsets[0]) + ", " + std::to_string(offsets[1]) + ", " +
                    std::to_string(offsets[2]) + " are out of order or past the end of the file (" +
                    std::to_string(file_size) + " bytes)");
    }
    GridWalk g;
    g.label = grid + " '" + name + "'";
    const std::string kHalf = "_HalfFloat";
    g.half = type.size() > kHalf.size() && type.compare(type.size() - kHalf.size(), kHalf.size(), kHalf) == 0;
    if (g.half) type.resize(type.size() - kHalf.size());
    const bool scalar_float = type == "Tree_float_5_4_3" || type == "Tree_double_5_4_3";
    g.value_size = type == "Tree_double_5_4_3" ? 8 : 4;
    g.data_size = g.half ? 2 : g.value_size;
    // Every grid's compression flags, metadata and transform: libopenvdb reads them for all
    // descriptors on open (readAllGridMetadata), instances and other value types included.
    SOKUDO_TRY(w.seek(offsets[0]));
    w.first_grid_byte_ = offsets[0];
    SOKUDO_TRY(w.read(&g.compression, 4, "grid compression flags"));
    int half = 0;  // libopenvdb reads half floats by this metadata, the descriptor names them
    SOKUDO_TRY(w.metadata(grid, &half));
    if (scalar_float && bool(half) != g.half) {
      return w.fail(g.label + ": the type name " + (g.half ? "says" : "does not say") +
                    " half floats but the metadata is_saved_as_half_float " + (half ? "does" : "does not"));
    }
    SOKUDO_TRY(w.transform(g.label));
    const std::string full_type = type + (g.half ? kHalf : "");
    if (!parent.empty()) {
      // Reading an instance reads its parent's tree: it must be one walked here, of the same type.
      auto it = walked.find(parent);
      if (it == walked.end() || it->second != full_type) {
        return error(ErrorCode::kUnsupported, path + ": " + g.label + " is an instance of '" + parent +
                                                  "', which is not an earlier float or double grid of its type");
      }
    } else if (scalar_float) {
      SOKUDO_TRY(w.tree(g, offsets[1], offsets[2]));
      walked[name] = full_type;
    }
    // Trees of other value types are not walked: sokudo refuses those grids by their type before
    // libopenvdb reads a tree (vdb_reader.cpp), and an instance of one is refused above.
    SOKUDO_TRY(w.seek(offsets[2]));
  }
  return Status::ok();
}

}  // namespace sokudo
