// Out-of-core mesh conversion (`sokudo mesh --memory MiB`): memory bounded by a spatial cell,
// not by the mesh.
//
//  1. Survey: every input is streamed once (MeshInput::facet_sink; STL, PLY, OBJ, binary or ASCII,
//     .gz too), checking it, taking each part's bounds and a fixed-size sample of facet centroids.
//  2. Cells: per part, a grid of cubes, halved until no cell holds more than the memory allows
//     by the sample's estimate (at most 1024 per axis).
//  3. Partition: the inputs are streamed again and each facet is filed (tools/cell_spill.h)
//     under every cell holding one of its corners; it is owned by the highest of those cells.
//  4. Per cell, in order: its facets are welded (STL: bitwise; PLY, OBJ: by file vertex), degenerate
//     ones dropped and normals computed as the in-memory path does (tools/mesh_converter.h). A corner's normal is right
//     in the corner's own cell, which holds every facet around it; the normals of the corners
//     of facets owned by a later cell are passed on to that cell, which takes them for its
//     corners outside itself. The owned facets, welded by position and normal, are clustered
//     into meshlets and paged like a part of the in-memory path (MeshObjectWriter).
//
// The result holds the same triangles with the same normals as the in-memory conversion (each
// corner's normal sums the same faces in the same order); meshlets do not cross cell borders,
// and vertices on a border are stored once per cell. Memory: two cells at a time (the one being
// clustered and the next being prepared; a cell is sized to take at most half the cap at about
// kCellBytesPerTriangle per triangle), or during the partition the spill batch (a quarter of the
// cap), plus the normals passed on across cell borders (24 bytes per cut corner), the archive's
// tables and, while a PLY file is read, its vertex element (12 bytes per vertex, 24 with
// normals: faces index it). Welding is bitwise only (a tolerance needs the whole mesh); OBJ is
// refused (its groups are parts that share vertices; cells are per part).
#pragma once

#include <string>
#include <vector>

#include "tools/mesh_converter.h"

namespace sokudo {

inline constexpr uint64_t kCellBytesPerTriangle = 320;

struct OutOfCoreOptions {
  uint64_t memory_bytes = uint64_t(1) << 30;
  uint64_t cell_triangles = 0;  // the most triangles a cell should hold; 0: from memory_bytes
};

// What converting `inputs` held whole would take, from their file sizes and formats (binary
// STL: 50 bytes a facet, ~64 MB per million triangles held; binary PLY ~19 bytes a triangle; a
// .gz counted as 4x its size; ASCII larger per triangle, so smaller here), and whether every
// input streams without a condition (STL, PLY; an OBJ goes out of core only with --memory: one
// whose groups share vertices with normals to compute is refused there).
struct WholeMeshEstimate {
  uint64_t bytes = 0;
  bool streams = true;
};
WholeMeshEstimate estimate_whole_mesh(const std::vector<std::string>& inputs);

// The cap `sokudo mesh` converts out of core within when no --memory is given: a quarter of the
// machine's memory when the mesh held whole would need more than half of it and it streams;
// else 0 (held whole).
uint64_t automatic_mesh_memory(const WholeMeshEstimate& e, uint64_t physical_bytes);

// Converts `inputs` within about ooc.memory_bytes; the cell spill goes beside `destination`.
Result<MeshConvertSummary> convert_mesh_out_of_core(const std::vector<std::string>& inputs, const MeshConvertOptions& o,
                                                    const OutOfCoreOptions& ooc, const std::string& destination,
                                                    ArchiveWriter& writer);

}  // namespace sokudo
