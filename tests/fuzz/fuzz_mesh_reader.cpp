// Fuzz target template for the mesh input readers (formats/io/mesh_reader.h): the input is written
// to a file with the format's extension and read by the reader named by SOKUDO_FUZZ_MESH_READER
// (read_obj, read_ply, read_stl); compiled once per reader (tests/fuzz/CMakeLists.txt). What a
// reader accepts must be self-consistent: every index inside the vertices, every coordinate
// finite, parts covering the triangles in order.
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
  return 0;
}
