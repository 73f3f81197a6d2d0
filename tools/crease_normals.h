// Vertex normals with creases: a vertex where faces meet at more than the crease angle is split
// into one vertex per smooth group, so a CAD part's flat faces shade flat and its edges stay sharp.
//
// Each corner (a triangle's use of a vertex) gets the area-weighted sum of the normals of the faces
// around its vertex that lie within the angle of its own face; corners of a vertex whose sums are
// equal share one vertex, the others become new vertices (same position) appended after the
// existing ones. With an angle of 180 every face counts and nothing splits: the smooth
// area-weighted normals.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace sokudo {

struct CreaseStats {
  uint64_t split = 0;  // vertices added
};

// positions / normals: x, y, z per vertex (normals resized to match on return); triangles: three
// vertex numbers each (renumbered in place). `fixed`: per vertex, true where the normal is the
// file's and must stay (those vertices are never split); empty: none fixed.
CreaseStats crease_normals(std::vector<float>& positions, std::vector<float>& normals, std::vector<uint32_t>& triangles,
                           double crease_degrees, const std::vector<bool>& fixed);

}  // namespace sokudo
