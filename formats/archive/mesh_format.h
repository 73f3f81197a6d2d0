// The mesh object of a .sok archive: on-disk records and page encoding (MeshView, which reads them,
// is formats/archive/mesh_view.h). The layout is specified in formats/archive/archive_format.md
// ("Mesh objects"); this header is its machine-readable half and the two must agree.
//
// A mesh object is: MeshParams in ObjectRecord::params, then three sections:
//   kMeshParts    MeshPartRecord[part_count]     one per input file / OBJ group / STL solid
//   kMeshPages    MeshPageRecord[page_count]     the streaming unit: one payload each
//   kMeshlets     MeshletRecord[meshlet_count]   GPU-ready culling data, page-major order
// A page's payload (4 KiB aligned, optionally zstd) holds, for the page's meshlets in order:
//   positions  vertex_count x (f32: float[3] | q16: uint16[4], x,y,z,0)   at offset 0
//   normals    vertex_count x (f32: float[3] | oct16: int16[2])          at normals_offset
//   indices    triangle_count x uint8[3], local to the meshlet's vertices at indices_offset
// q16 positions decode as box_min + float(q) * q_scale (float arithmetic, per axis) with the
// page's box_min / q_scale; position_error_bound is the largest |decoded - source| measured.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/archive_reader.h"
#include "formats/archive/archive_writer.h"

namespace sokudo {

namespace sok {

enum class MeshSection : uint32_t { kMeshParts = 16, kMeshPages = 17, kMeshlets = 18 };
enum class PositionFormat : uint8_t { kF32 = 0, kQ16 = 1 };
enum class NormalFormat : uint8_t { kF32 = 0, kOct16 = 1 };
enum class NormalSource : uint8_t { kFile = 0, kAreaWeighted = 1, kMixed = 2 };

inline constexpr uint32_t kMeshMaxVertices = 256;   // per meshlet (local indices are uint8)
inline constexpr uint32_t kMeshMaxTriangles = 256;  // per meshlet
inline constexpr uint32_t kMeshPageBytes = 65536;   // decoded page size target (a single meshlet may exceed)

struct MeshParams {  // ObjectRecord::params for kMesh
  uint32_t part_count;
  uint32_t page_count;
  uint64_t meshlet_count;
  uint64_t vertex_count;          // distinct vertices after welding (what the source shares)
  uint64_t triangle_count;        // stored triangles (after degenerate removal)
  uint64_t meshlet_vertex_count;  // vertices stored in pages (shared vertices repeat per meshlet)
  uint64_t degenerate_count;      // triangles dropped: repeated vertex or zero area
  uint64_t welded_count;          // input corners / vertices merged into another by welding
  uint32_t max_vertices;          // limits the meshlets were built with
  uint32_t max_triangles;
  uint8_t position_format;  // PositionFormat
  uint8_t normal_format;    // NormalFormat
  uint8_t normal_source;    // NormalSource
  uint8_t codec;            // Codec of the page payloads (per page in MeshPageRecord)
  uint32_t flags;
  double bounds_min[3];  // over all stored (decoded) positions
  double bounds_max[3];
  double position_error_bound;  // max |decoded - source| over all axes and vertices (0: f32)
  double mean_sphere_radius;    // mean MeshletRecord::radius
  double weld_tolerance;        // model units; 0: bitwise-equal coordinates only
  uint64_t input_bytes;
  double crease_angle;          // degrees computed normals were split at (180: smooth; 0: not recorded)
  uint64_t split_vertex_count;  // vertices added by that split (counted in vertex_count)
  uint64_t reserved[30];
};
static_assert(sizeof(MeshParams) <= sizeof(ObjectRecord::params));

struct MeshPartRecord {
  char name[64];  // NUL padded
  uint32_t first_page, page_count;
  uint32_t first_meshlet, meshlet_count;
  uint64_t vertex_count;  // distinct vertices of the part
  uint64_t triangle_count;
  float bounds_min[3], bounds_max[3];
  uint64_t reserved[1];
};
static_assert(sizeof(MeshPartRecord) == 128);

struct MeshPageRecord {
  uint64_t offset;        // payload offset (multiple of kPayloadAlignment)
  uint64_t checksum;      // XXH3-64 of the stored payload bytes
  uint32_t stored_size;   // bytes as stored (compressed size for zstd)
  uint32_t decoded_size;  // bytes after decoding
  uint8_t codec;          // Codec
  uint8_t reserved0[3];
  uint32_t part;
  uint32_t first_meshlet, meshlet_count;
  uint32_t vertex_count, triangle_count;
  uint32_t normals_offset;  // byte offsets inside the decoded page
  uint32_t indices_offset;
  float box_min[3], box_max[3];  // bounds of the page's decoded positions
  float sphere[4];               // center xyz, radius: contains the page's meshlet spheres
  float q_scale[3];              // q16: (box_max - box_min) / 65535 as used for decoding
  uint32_t reserved1;
};
static_assert(sizeof(MeshPageRecord) == 112);

// 64 bytes, 16-byte aligned fields: read straight into a GPU storage buffer.
// Cone culling (orthographic view direction v, normalised): cull when dot(v, cone_axis) >= cone_cutoff;
// perspective: cull when dot(normalize(cone_apex - camera), cone_axis) >= cone_cutoff.
// cone_cutoff = 1 means the normals spread too far to cull.
struct MeshletRecord {
  float center[3];  // bounding sphere (model units); contains every vertex
  float radius;
  float cone_apex[3];
  float cone_cutoff;
  float cone_axis[3];
  uint32_t page;
  uint32_t vertex_offset;    // first vertex inside the page's vertex arrays
  uint32_t triangle_offset;  // first triangle inside the page's index array
  uint16_t vertex_count;     // 1..256
  uint16_t triangle_count;   // 1..256
  uint32_t part;
};
static_assert(sizeof(MeshletRecord) == 64);

}  // namespace sok

// Size in bytes of one position / normal in a page.
inline uint32_t position_stride(sok::PositionFormat f) { return f == sok::PositionFormat::kQ16 ? 8 : 12; }
inline uint32_t normal_stride(sok::NormalFormat f) { return f == sok::NormalFormat::kOct16 ? 4 : 12; }
// Layout of a decoded page: normals and indices offsets (16-byte aligned), total size.
struct PageLayout {
  uint32_t normals_offset, indices_offset, size;
};
PageLayout page_layout(sok::PositionFormat pf, sok::NormalFormat nf, uint32_t vertices, uint32_t triangles);

// Octahedral normal encoding (Cigolle et al., "A Survey of Efficient Representations for
// Independent Unit Vectors", JCGT 2014), snorm16 per component.
void encode_oct16(const float n[3], int16_t out[2]);
void decode_oct16(const int16_t in[2], float n[3]);

// Re-appends the payloads a mesh section points at into `to` and rewrites `table` (the section's
// bytes) to the new offsets; sections that point at no payload are left as they are.
Status relocate_mesh_section(const Archive& from, const sok::SectionRecord& section, std::vector<unsigned char>& table,
                             ArchiveWriter& to);

}  // namespace sokudo
