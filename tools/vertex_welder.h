// VertexWelder: merges coincident vertices of a vertex range that shares nothing (STL corners).
//
// Tolerance 0 (the default): vertices weld when their coordinates are bitwise equal (with -0 and
// +0 equal): exact, no position moves. Tolerance T > 0: a vertex welds onto the first earlier
// representative within T along every axis (Chebyshev distance <= T, found through a grid of
// cell size T); representatives never merge among themselves, so no vertex moves by more than T
// per axis. Both are deterministic (file order).
#pragma once

#include <cstdint>
#include <vector>

namespace sokudo {

// For vertices [begin, end) of positions (xyz floats) sets remap[v - begin] (end - begin entries,
// which the caller provides; they are written, never read before) to the vertex that v welds onto
// (itself when it is a representative). Returns how many vertices were merged away.
uint64_t weld_vertices(const std::vector<float>& positions, uint64_t begin, uint64_t end, double tolerance,
                       uint32_t* remap);

}  // namespace sokudo
