// MeshletBuilder: triangles -> meshlets (<= max_vertices, <= max_triangles each) in spatial order,
// and the culling bounds of one meshlet (bounding sphere + normal cone).
//
// The triangles are first split into spatial chunks by recursive median bisection of their
// centroids along the longest axis (a kd-tree; the leaf order is the output order, so meshlets
// that are neighbours in the file are neighbours in space). Each chunk is clusterized on its own,
// in parallel (TBB), with chunk-local vertex numbering so the clusterizer's working set stays
// small: greedy growth by shared vertices scored by distance to the meshlet's centre and by
// normal-cone spread, after meshoptimizer 0.18's meshopt_buildMeshlets (Kapoulkine), with the
// candidates kept in a frontier list whose per-triangle state is updated as vertices join.
// Chunks are large (131,072 triangles by default) because the meshlets cut at a chunk border are
// fragments with fewer triangles for their sphere: with 16,384-triangle chunks the mean sphere
// radius was 2-4% above meshopt's, with 131,072 it is below (docs/meshes.md has the figures).
//
// Bounds follow Wihlidal, "Optimizing the Graphics Pipeline with Compute" (GDC 2016) and
// meshoptimizer's meshopt_computeClusterBounds / niagara's cone culling: the sphere is the
// smallest enclosing sphere (Welzl's algorithm, move-to-front) with the radius recomputed exactly
// (in double, rounded up) so it contains every vertex; cone axis = the better of the mean unit
// triangle normal and the centre of the unit normals' smallest enclosing sphere (meshoptimizer's
// axis), cutoff = sin of the widest normal's angle to the axis (with a safety margin, rounded
// up), apex on the axis behind every triangle's plane. A cone wider than acos(0.1) is
// marked unusable (cutoff 1).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace sokudo {

struct MeshletOptions {
  uint32_t max_vertices = 64;         // 3..256
  uint32_t max_triangles = 124;       // 1..256
  float cone_weight = 0.25f;          // meshopt_buildMeshlets' trade-off between size and cone spread
  uint32_t chunk_triangles = 131072;  // spatial chunk size (the unit of parallel work)
};

struct BuiltMeshlet {
  uint32_t vertex_offset, triangle_offset;  // into MeshletChunk::vertices / triangles (in triangles)
  uint32_t vertex_count, triangle_count;
};

// The meshlets of one spatial chunk.
struct MeshletChunk {
  std::vector<BuiltMeshlet> meshlets;
  std::vector<uint32_t> vertices;  // global vertex ids
  std::vector<uint8_t> triangles;  // 3 local indices per triangle, no padding
};

// Clusterizes `indices` (triangles; global vertex ids into positions, xyz floats). Chunks come back
// in spatial order. `progress(triangles_done)` is called from worker threads (may be empty).
std::vector<MeshletChunk> build_meshlets(const float* positions, size_t vertex_count, std::span<const uint32_t> indices,
                                         const MeshletOptions& options,
                                         const std::function<void(uint64_t)>& progress = {});

struct MeshletBounds {
  float center[3], radius;
  float cone_apex[3], cone_axis[3], cone_cutoff;  // cutoff 1: no cone culling possible
};

// Bounds of one meshlet: `verts` holds its vertex positions (xyz, vertex_count of them) and
// `triangles` its local indices.
MeshletBounds compute_meshlet_bounds(const float* verts, uint32_t vertex_count, const uint8_t* triangles,
                                     uint32_t triangle_count);

}  // namespace sokudo
