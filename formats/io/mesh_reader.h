// Mesh input readers: OBJ (obj_reader.cpp), PLY ASCII / binary / .ply.gz (ply_reader.cpp),
// STL ASCII / binary (stl_reader.cpp), picked by formats/io/mesh_reader_registry.cpp.
//
// Every reader streams its file through a buffered zlib reader (gzread reads plain files as they
// are, so .gz inputs need no special path) and appends to one MeshInput: triangles only,
// polygons triangulated by ear clipping (formats/io/polygon_triangulator.h). Errors name the file,
// the line (text formats) or element index (binary) and the cause; NaN / Inf coordinates are
// rejected. Welding, degenerate removal and normals are the converter's job (tools/).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

// A facet handed to MeshInput::facet_sink: nine coordinates (checked finite); for an indexed
// file also its three vertex numbers (in the file) and, where the file has them, the vertices'
// normals (NaN where missing). STL gives neither.
struct FacetCorners {
  const float* positions;
  const uint32_t* vertices = nullptr;
  const float* normals = nullptr;
};

struct MeshInput {
  std::vector<float> positions;     // x, y, z per vertex
  std::vector<float> normals;       // empty, or x, y, z per vertex (from the file)
  std::vector<uint32_t> triangles;  // three vertex indices per triangle
  struct Part {
    std::string name;
    uint64_t first_triangle = 0, triangle_count = 0;
  };
  std::vector<Part> parts;  // consecutive triangle ranges, in file order
  // Vertex ranges [begin, end) whose corners share nothing (STL): the converter welds them.
  std::vector<std::pair<uint64_t, uint64_t>> weld_ranges;
  uint64_t polygons = 0;    // faces read (before triangulation)
  uint64_t bytes_read = 0;  // file bytes (compressed size for .gz)
  std::string format;       // "obj", "ply", "stl"
  std::string description;  // one line for the summary
  // Streaming (tools/mesh_out_of_core.h): when set, the readers hand each facet to the sink
  // instead of appending it, so memory does not grow with the faces (a PLY file's vertex element
  // and an OBJ file's v / vn arrays are still held: faces index them); parts are still recorded.
  // A sink's error stops the read.
  std::function<Status(const FacetCorners& facet, size_t part)> facet_sink;
  // Streaming an OBJ: whether two of its groups (parts) use one vertex. The out-of-core path
  // converts a part's cells on their own, so normals computed there would differ from the whole
  // mesh's, which a shared vertex averages over both parts.
  bool parts_share_vertices = false;
  // Streaming an indexed file (PLY): called where its faces begin, its vertices read (in
  // positions / normals), with the face count its header declares. An error stops the read.
  std::function<Status(uint64_t faces_declared)> faces_begin;
};

struct MeshReaderEntry {
  const char* name;  // "obj"
  std::vector<std::string> extensions;
  bool (*probe)(const unsigned char* head, size_t n, uint64_t file_size);  // may be null
  // Appends the file's triangles to `mesh` as one or more parts; `stem` names parts that the file
  // does not name itself.
  Status (*read)(const std::string& path, const std::string& stem, MeshInput& mesh);
};

const std::vector<MeshReaderEntry>& mesh_readers();
// Reads one input file (format by magic bytes, then extension) and appends it to `mesh`.
Status read_mesh_file(const std::string& path, const std::string& stem, MeshInput& mesh);

// Built-in readers (one file each).
Status read_obj(const std::string& path, const std::string& stem, MeshInput& mesh);
Status read_ply(const std::string& path, const std::string& stem, MeshInput& mesh);
Status read_stl(const std::string& path, const std::string& stem, MeshInput& mesh);
bool probe_ply(const unsigned char* head, size_t n, uint64_t file_size);
bool probe_stl(const unsigned char* head, size_t n, uint64_t file_size);

}  // namespace sokudo
