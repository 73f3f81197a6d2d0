// MeshletBuilder: triangles -> meshlets (<= max_vertices, <= max_triangles each) in spatial order,
// and the culling bounds of one meshlet (bounding sphere + normal cone).
//
// The triangles are first split into spatial chunks by recursive median bisection of their
// centroids along the longest axis (a kd-tree; the leaf order is the output order, so meshlets
// that are neighbours in the file are neighbours in space). Each chunk is clusterized on its own,
// in parallel (TBB), with chunk-local vertex numbering so the clusterizer's working set stays in
// cache: meshoptimizer's meshopt_buildMeshlets (greedy growth by shared vertices, scored by
// distance to the meshlet's sphere and by normal-cone spread; Kapoulkine, meshoptimizer 0.18),
// or, for limits it does not support (256 vertices, a triangle limit not a multiple of 4), a
// greedy scan over the chunk's triangles in meshopt_spatialSortTriangles order.
//
// Bounds follow Wihlidal, "Optimizing the Graphics Pipeline with Compute" (GDC 2016) and
// meshoptimizer's meshopt_computeClusterBounds / niagara's cone culling: sphere from
// meshoptimizer's centre with the radius recomputed exactly (in double, rounded up) so it contains
// every vertex; cone axis = normalised sum of unit triangle normals, cutoff = sin of the widest
// normal's angle to the axis (with a safety margin, rounded up), apex on the axis behind every
// triangle's plane. A cone wider than acos(0.1) is marked unusable (cutoff 1).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace sokudo {

struct MeshletOptions {
  uint32_t max_vertices = 64;    // 3..256
  uint32_t max_triangles = 124;  // 1..256
  float cone_weight = 0.25f;     // meshopt_buildMeshlets' trade-off between size and cone spread
  uint32_t chunk_triangles = 16384;  // spatial chunk size (the unit of parallel work)
};

struct BuiltMeshlet {
  uint32_t vertex_offset, triangle_offset;  // into MeshletChunk::vertices / triangles (in triangles)
  uint32_t vertex_count, triangle_count;
};

// The meshlets of one spatial chunk.
struct MeshletChunk {
  std::vector<BuiltMeshlet> meshlets;
  std::vector<uint32_t> vertices;   // global vertex ids
  std::vector<uint8_t> triangles;   // 3 local indices per triangle, no padding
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
