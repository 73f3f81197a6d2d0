// Fuzz target template for the mesh input readers (formats/io/mesh_reader.h): the input is written
// to a file with the format's extension and read by the reader named by SOKUDO_FUZZ_MESH_READER
// (read_obj, read_ply, read_stl); compiled once per reader (tests/fuzz/CMakeLists.txt). What a
// reader accepts must be self-consistent: every index inside the vertices, every coordinate
// finite, parts covering the triangles in order; and streamed (MeshInput::facet_sink, the
// out-of-core path's read) it must hand on the same triangles: the same corners, the same vertex
// numbers where it gives them, in the same parts, accepting and refusing alike.
#include <cmath>

#include "formats/io/mesh_reader.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::write_scratch(data, size, SOKUDO_FUZZ_SUFFIX);
  MeshInput mesh;
  Status s = SOKUDO_FUZZ_MESH_READER(path, "fuzz", mesh);
  if (!s.is_ok()) return 0;
  const uint64_t vertices = mesh.positions.size() / 3;
  if (mesh.positions.size() % 3 != 0 || mesh.triangles.size() % 3 != 0) __builtin_trap();
  if (!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) __builtin_trap();
  for (uint32_t i : mesh.triangles) {
    if (i >= vertices) __builtin_trap();  // an accepted index must name a vertex
  }
  for (float p : mesh.positions) {
    if (!std::isfinite(p)) __builtin_trap();  // readers reject NaN / Inf coordinates
  }
  uint64_t next = 0;
  for (const auto& part : mesh.parts) {
    if (part.first_triangle != next) __builtin_trap();
    next += part.triangle_count;
  }
  if (next != mesh.triangles.size() / 3) __builtin_trap();
  // The same file streamed. A PLY's faces are streamed after its vertices (faces_begin unset).
  MeshInput streamed;
  uint64_t t = 0;
  streamed.facet_sink = [&](const FacetCorners& f, size_t part) -> Status {
    if (t >= mesh.triangles.size() / 3 || part >= mesh.parts.size()) __builtin_trap();
    const auto& pt = mesh.parts[part];
    if (t < pt.first_triangle || t >= pt.first_triangle + pt.triangle_count) __builtin_trap();
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = mesh.triangles[t * 3 + size_t(k)];
      for (int a = 0; a < 3; ++a)
        if (f.positions[k * 3 + a] != mesh.positions[size_t(v) * 3 + size_t(a)]) __builtin_trap();
      if (f.vertices && f.vertices[k] != v) __builtin_trap();
    }
    ++t;
    return Status::ok();
  };
  if (!SOKUDO_FUZZ_MESH_READER(path, "fuzz", streamed).is_ok() || t != mesh.triangles.size() / 3) __builtin_trap();
  return 0;
}
