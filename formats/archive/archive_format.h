// The .sok archive: on-disk records. The layout is specified in formats/archive/archive_format.md; this
// header is its machine-readable half and the two must agree. All integers little-endian, all
// records fixed-size and naturally aligned so a mapped file can be read in place.
#pragma once

#include <cstddef>
#include <cstdint>

namespace sokudo::sok {

inline constexpr unsigned char kMagic[8] = {0x89, 'S', 'O', 'K', '\r', '\n', 0x1a, '\n'};
inline constexpr uint16_t kVersionMajor = 1;
// 1.1: VolumeParams::axes, MeshParams::crease_angle; 1.2: shared payloads; 1.3: paged brick directories
inline constexpr uint16_t kVersionMinor = 3;
inline constexpr uint64_t kPayloadAlignment = 4096;  // every brick / page payload starts here
inline constexpr uint64_t kTableAlignment = 64;      // every section starts on this boundary
inline constexpr uint32_t kBrickX = 64, kBrickY = 32, kBrickZ = 32;
inline constexpr uint64_t kBrickVoxels = uint64_t(kBrickX) * kBrickY * kBrickZ;  // 65536

// Incompatible features: a reader refuses a file with a bit it does not know.
inline constexpr uint64_t kIncompatPagedDirectory = 1ull << 0;  // 1.3: a level's directory is paged
inline constexpr uint64_t kIncompatKnown = kIncompatPagedDirectory;
// Compatible features: informational, unknown bits are ignored.
inline constexpr uint64_t kCompatMpiWritten = 1ull << 0;  // written by the MPI path (same bytes)

struct FileHeader {  // at offset 0, padded with zeros to kPayloadAlignment
  unsigned char magic[8];
  uint16_t version_major;
  uint16_t version_minor;
  uint32_t header_size;  // sizeof(FileHeader)
  uint64_t incompat_flags;
  uint64_t compat_flags;
  uint64_t file_size;   // the whole file, for truncation checks
  uint64_t toc_offset;  // ObjectRecord[object_count] then SectionRecord[section_count]
  uint64_t toc_size;
  uint64_t toc_checksum;  // XXH3-64 of the toc bytes
  uint32_t object_count;
  uint32_t section_count;
  uint64_t reserved[6];
  uint64_t header_checksum;  // XXH3-64 of this struct with this field zero
};
static_assert(sizeof(FileHeader) == 128);

enum class ObjectKind : uint32_t { kVolume = 1, kMesh = 2 };

enum class LodFilter : uint8_t { kMean = 0, kMax = 1 };
enum class Codec : uint8_t { kNone = 0, kZstd = 1 };
enum class BrickState : uint8_t { kEmpty = 0, kConstant = 1, kStored = 2 };
enum class EmptyRule : uint8_t { kNone = 0, kBand = 1 };

struct VolumeParams {  // ObjectRecord::params for kVolume
  uint64_t dims[3];    // level 0, voxels
  uint32_t timesteps;
  uint32_t levels;       // level 0 .. levels-1; the last fits in one brick
  uint32_t brick[3];     // 64, 32, 32
  uint8_t source_dtype;  // DType of the values the input described (after its scaling)
  uint8_t stored_dtype;  // DType of brick voxels
  uint8_t lod_filter;    // LodFilter
  uint8_t empty_rule;    // EmptyRule
  double spacing[3];
  double origin[3];  // physical position of voxel (0,0,0)'s corner
  double time_step;  // seconds, 0 unknown
  double scale;      // physical value = stored * scale + offset
  double offset;
  double value_min, value_max;  // physical, over all finite level-0 voxels
  double error_bound;           // max |extracted - source| measured during conversion
  double empty_lo, empty_hi;    // physical band whose bricks are empty (when empty_rule=kBand)
  double empty_fill;            // physical value an empty brick reads back as
  uint64_t nonfinite_count;     // NaN / Inf voxels met in a float source
  uint64_t clamped_count;       // voxels outside the quantization window (clamped)
  char units[16];               // spatial units, NUL padded
  uint64_t reserved[6];
  // 1.1: the voxel-to-world linear map, column-major: column a is the world vector of one voxel
  // step along axis a (rotation, flips and shear kept; |column a| == spacing[a]), so a point p in
  // voxel coordinates (voxel i spans [i, i + 1)) lies at origin + axes * p. All zero (every 1.0
  // archive, and every axis-aligned volume): diag(spacing).
  double axes[9];
};
static_assert(sizeof(VolumeParams) == 320);
// True when the volume carries its own voxel-to-world map (else it is diag(spacing)).
inline bool has_axes(const VolumeParams& p) {
  for (double a : p.axes)
    if (a != 0) return true;
  return false;
}

struct ObjectRecord {
  char name[64];  // NUL padded, unique within the archive
  uint32_t kind;  // ObjectKind
  uint32_t flags;
  uint32_t first_section;  // index into the SectionRecord array
  uint32_t section_count;
  unsigned char params[432];  // VolumeParams, or the mesh's params (formats/archive/mesh_format.h)
};
static_assert(sizeof(ObjectRecord) == 512);

enum class SectionType : uint32_t {
  kLevelTable = 1,      // LevelRecord[timesteps * levels], index t * levels + level
  kBrickDirectory = 2,  // BrickEntry[brick count of one (t, level)]
  kBrickPageTable = 3,  // 1.3: uint32_t[pages of one (t, level)], then its kBrickPages section
  kBrickPages = 4,      // 1.3: the absent entry, then BrickEntry[kPageEntries] per stored page
  // 16.. : mesh sections, see formats/archive/mesh_format.h
};

struct SectionRecord {
  uint32_t object;  // owning object index
  uint32_t type;    // SectionType
  uint64_t offset;  // multiple of kTableAlignment
  uint64_t size;    // bytes = count * stride
  uint64_t count;
  uint32_t stride;
  uint32_t flags;
  uint64_t checksum;  // XXH3-64 of the section bytes
  uint64_t reserved;
};
static_assert(sizeof(SectionRecord) == 56);

struct LevelRecord {
  uint32_t time;
  uint32_t level;
  uint64_t dims[3];            // this level's voxel dims: ceil(previous / 2)
  uint32_t grid[3];            // bricks along x, y, z
  uint32_t directory_section;  // index into the SectionRecord array
  uint64_t brick_count;        // grid[0] * grid[1] * grid[2]
  uint64_t empty_count, constant_count, stored_count;
  uint64_t stored_bytes;  // payload bytes of this level (without alignment padding)
};
static_assert(sizeof(LevelRecord) == 88);

// Brick (bx, by, bz) of a level is entry bx + grid[0] * (by + grid[1] * bz).
// A stored payload always holds a full 64x32x32 brick, x fastest; voxels beyond the true extent
// repeat the nearest edge voxel (clamp to edge), so filtering at the volume border needs no case.
struct BrickEntry {
  uint64_t offset;         // payload offset (multiple of kPayloadAlignment), 0 if none
  uint64_t checksum;       // XXH3-64 of the stored payload bytes, 0 if none
  uint32_t stored_size;    // payload bytes as stored (compressed size for zstd)
  uint16_t extent[3];      // true voxel extent inside the brick (<= brick dims)
  uint8_t codec;           // Codec
  uint8_t state;           // BrickState
  uint32_t occupied;       // voxels outside the empty band (all voxels without a band)
  double min, max;         // physical values over the true extent; constant: min == max
  uint64_t constant_bits;  // kConstant: the stored-type bit pattern of the value
  double mean;             // physical mean over the true extent
};
static_assert(sizeof(BrickEntry) == 64);

// Paged directories (1.3): bricks in pages of kPageBricks^3, page (px, py, pz) of a level is table
// entry px + pages[0] * (py + pages[1] * pz), pages[a] = ceil(grid[a] / kPageBricks); brick
// (bx, by, bz) is slot (bx % 16) + 16 * ((by % 16) + 16 * (bz % 16)) of its page. A table entry is
// the page's index among the stored pages, or kAbsentPage: every brick of an absent page has the
// level's absent entry (pages entry 0) with its own true extent, and `occupied` 0, or the extent's
// voxel count when the absent entry says kOccupiedAll. Slots outside the grid are all zero.
inline constexpr uint64_t kPageBricks = 16;
inline constexpr uint64_t kPageEntries = kPageBricks * kPageBricks * kPageBricks;  // 4096
inline constexpr uint32_t kAbsentPage = 0xffffffffu;
inline constexpr uint32_t kOccupiedAll = 0xffffffffu;

// Two stored bricks whose entries describe their payloads alike (size, codec, checksum), wherever
// each lies: the condition for sharing one payload (archive_format.md "Shared payloads").
inline bool same_payload_description(const BrickEntry& a, const BrickEntry& b) {
  return a.state == uint8_t(BrickState::kStored) && b.state == uint8_t(BrickState::kStored) &&
         a.stored_size == b.stored_size && a.codec == b.codec && a.checksum == b.checksum;
}

}  // namespace sokudo::sok
