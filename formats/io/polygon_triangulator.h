// Triangulation of one polygon face (OBJ and PLY faces of any size, convex or concave).
//
// Ear clipping (Eberly, "Triangulation by Ear Clipping", Geometric Tools 2002; the handling of
// coincident bridge vertices follows mapbox/earcut) in the plane of the polygon's Newell normal.
// Triangles keep the polygon's winding. Weakly simple polygons (a hole joined by a doubled
// bridge edge, as the assimp concave test model has) triangulate exactly: the triangles' areas
// add up to the polygon's. A self-intersecting polygon, where no ear exists, falls back to
// clipping the remaining vertices as a fan, so every face yields n - 2 triangles.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace sokudo {

// Appends the triangles of polygon `corners` (vertex indices into positions, xyz floats) to out.
// Triangles and quads that are convex take a fast path.
void triangulate_polygon(std::span<const uint32_t> corners, const float* positions, std::vector<uint32_t>& out);

}  // namespace sokudo
