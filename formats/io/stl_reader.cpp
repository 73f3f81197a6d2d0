// STL: binary (80-byte header, uint32 count, 50 bytes per facet) and ASCII (solid / facet /
// outer loop / vertex / endloop / endfacet / endsolid; several solids per file, each a part).
// Facet normals are ignored: vertex normals are computed after welding. STL shares no vertices:
// every corner is appended as its own vertex and the range is marked for welding.
#include <sys/stat.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <memory>

#include "formats/io/gz_stream.h"
#include "formats/io/mesh_reader.h"
#include "formats/io/mesh_text_parse.h"

namespace sokudo {

namespace {

bool is_binary_size(uint64_t file_size, const unsigned char* head, size_t n) {
  if (n < 84 || file_size < 84) return false;
  uint32_t count;
  std::memcpy(&count, head + 80, 4);
  return file_size == 84 + uint64_t(count) * 50;
}

uint64_t plain_file_size(const std::string& path) {
  struct stat s {};
  return stat(path.c_str(), &s) == 0 ? uint64_t(s.st_size) : 0;
}

// The binary header's facet count (little endian, after the 80-byte header).
uint32_t header_count(const unsigned char* head) {
  uint32_t count;
  std::memcpy(&count, head + 80, 4);
  if (std::endian::native == std::endian::big) count = __builtin_bswap32(count);
  return count;
}

// One read_stl call's state, passed by reference through the steps below; the ASCII fields
// (line_no on) are the keyword parser's, which needs them across lines.
struct StlReader {
  GzStream& in;
  const std::string& path;
  const std::string& stem;
  MeshInput& mesh;
  uint64_t fsize = 0;  // of the file as stored (0 when stat fails)
  uint64_t facets = 0;
  uint64_t line_no = 0;
  bool in_solid = false, in_loop = false;
  int corners = 0;  // vertices read in the current loop
  float loop[9];    // their coordinates
  uint64_t solids = 0;

  Status fail(const std::string& why) const { return error(ErrorCode::kFormat, path + ": " + why); }
  Status fail_line(const std::string& why) const { return fail("line " + std::to_string(line_no) + ": " + why); }
};

// Appends a facet's three corners as new vertices, or hands them to the mesh's facet sink.
Status add_facet(MeshInput& mesh, const float* v) {
  if (mesh.facet_sink) return mesh.facet_sink({v}, mesh.parts.size() - 1);
  const uint32_t b = uint32_t(mesh.positions.size() / 3);
  mesh.positions.insert(mesh.positions.end(), v, v + 9);
  mesh.triangles.insert(mesh.triangles.end(), {b, b + 1, b + 2});
  return Status::ok();
}

// Reads a binary STL (the size rule matched, so head holds the 84-byte header): one part, three
// new vertices per facet. Coordinates must be finite; the attribute bytes are ignored.
Status read_binary(StlReader& r, const unsigned char* head) {
  GzStream& in = r.in;
  MeshInput& mesh = r.mesh;
  const uint32_t count = header_count(head);
  in.advance(84);
  if (!mesh.facet_sink && mesh.positions.size() / 3 + uint64_t(count) * 3 > 0xffffffffull) {
    return r.fail("too many facets for 32-bit indices");
  }
  mesh.parts.push_back({r.stem, mesh.triangles.size() / 3, count});
  if (!mesh.facet_sink) {
    mesh.positions.reserve(mesh.positions.size() + size_t(count) * 9);
    mesh.triangles.reserve(mesh.triangles.size() + size_t(count) * 3);
  }
  for (uint64_t i = 0; i < count; ++i) {
    const unsigned char* f = in.peek(50);
    if (!f) {
      return in.status().is_ok() ? r.fail("truncated at facet " + std::to_string(i) + " of " + std::to_string(count))
                                 : in.status();
    }
    float v[9];
    std::memcpy(v, f + 12, 36);
    for (int k = 0; k < 9; ++k) {
      if (!std::isfinite(v[k])) {
        return r.fail("facet " + std::to_string(i) + " (byte " + std::to_string(84 + i * 50) + ") vertex " +
                      std::to_string(k / 3) + " has a non-finite coordinate");
      }
    }
    in.advance(50);
    SOKUDO_TRY(add_facet(mesh, v));
  }
  r.facets = count;
  mesh.description = "STL binary, " + std::to_string(count) + " facets";
  return Status::ok();
}

// Not binary by its size. Without "solid" at the start it is not ASCII either: say what the
// binary reading would have needed (a face count that does not match the file size).
Status check_ascii_start(const StlReader& r, const unsigned char* head) {
  size_t lead = 0;
  while (head && lead < 84 && text::is_space(char(head[lead]))) ++lead;
  if (head && (lead + 5 > 84 || std::memcmp(head + lead, "solid", 5) != 0)) {
    const uint32_t count = header_count(head);
    return r.fail("neither ASCII (no 'solid' at the start) nor binary STL: the header's face count " +
                  std::to_string(count) + " needs a file of 84 + 50 x " + std::to_string(count) + " = " +
                  std::to_string(84 + 50 * uint64_t(count)) + " bytes, the file has " + std::to_string(r.fsize));
  }
  return Status::ok();
}

// A "vertex x y z" line (s: what follows the keyword): the next corner of the open loop.
Status read_vertex(StlReader& r, std::string_view s) {
  if (!r.in_loop) return r.fail_line("vertex outside a loop");
  if (r.corners == 3) return r.fail_line("facet with more than 3 vertices");
  for (int a = 0; a < 3; ++a) {
    const std::string_view t = text::token(s);
    float c;
    if (!text::parse_number(t, c)) return r.fail_line("bad coordinate '" + std::string(t) + "'");
    if (!std::isfinite(c)) {
      return r.fail_line("facet " + std::to_string(r.facets) + " vertex " + std::to_string(r.corners) +
                         " has a non-finite coordinate (" + std::string(t) + ")");
    }
    r.loop[r.corners * 3 + a] = c;
  }
  ++r.corners;
  return Status::ok();
}

// "endloop": the loop's three corners become a facet of the current solid's part.
Status end_loop(StlReader& r) {
  if (!r.in_loop || r.corners != 3) {
    return r.fail_line("loop with " + std::to_string(r.corners) + " vertices (needs 3)");
  }
  r.in_loop = false;
  MeshInput& mesh = r.mesh;
  if (!mesh.facet_sink && mesh.positions.size() / 3 + 3 > 0xffffffffull)
    return r.fail("too many facets for 32-bit indices");
  SOKUDO_TRY(add_facet(r.mesh, r.loop));
  r.mesh.parts.back().triangle_count++;
  ++r.facets;
  return Status::ok();
}

// One ASCII line's statement (kw, then the rest s), checked against where it may appear: a
// solid holds facets, a facet's "outer loop" holds the vertices.
Status read_statement(StlReader& r, std::string_view kw, std::string_view s) {
  if (kw == "solid") {
    if (r.in_solid) return r.fail_line("'solid' inside a solid (missing endsolid)");
    r.in_solid = true;
    ++r.solids;
    text::skip_space(s);
    while (!s.empty() && text::is_space(s.back())) s.remove_suffix(1);
    r.mesh.parts.push_back({s.empty() ? r.stem : std::string(s), r.mesh.triangles.size() / 3, 0});
  } else if (kw == "endsolid") {
    if (!r.in_solid || r.in_loop) return r.fail_line("unexpected endsolid");
    r.in_solid = false;
  } else if (kw == "facet" || kw == "endfacet") {
    if (!r.in_solid || r.in_loop) return r.fail_line("unexpected " + std::string(kw));
  } else if (kw == "outer") {
    if (!r.in_solid || r.in_loop) return r.fail_line("unexpected outer loop");
    r.in_loop = true;
    r.corners = 0;
  } else if (kw == "vertex") {
    return read_vertex(r, s);
  } else if (kw == "endloop") {
    return end_loop(r);
  } else {
    // Binary bytes after a "solid" header land here: show the keyword printable and short.
    std::string shown;
    for (char c : kw.substr(0, 32)) shown += (c >= 0x20 && c < 0x7f) ? c : '?';
    return r.fail_line(
        "unknown keyword '" + shown + "'" +
        (r.fsize < 84 ? "" : " (not binary STL either: the size does not match 84 + 50 x the face count)"));
  }
  return Status::ok();
}

// Reads an ASCII STL, line by line: every solid is a part, every facet three new vertices.
Status read_ascii(StlReader& r) {
  std::string_view line;
  while (r.in.next_line(line)) {
    ++r.line_no;
    std::string_view s = line;
    const std::string_view kw = text::token(s);
    if (kw.empty()) continue;
    SOKUDO_TRY(read_statement(r, kw, s));
  }
  if (!r.in.status().is_ok()) return r.in.status();
  if (r.in_loop || r.in_solid) {
    // A missing final endsolid is common and harmless; a cut-off facet is not.
    if (r.in_loop) return r.fail("ends inside a facet (truncated?)");
  }
  if (r.solids == 0) return r.fail("no solid found");
  if (r.facets == 0) {
    return r.fail("no facets: neither a binary STL (the size is not 84 + 50 x count) nor an ASCII one with facets");
  }
  r.mesh.description = "STL ascii, " + std::to_string(r.solids) + " solid" + (r.solids == 1 ? "" : "s") + ", " +
                       std::to_string(r.facets) + " facets";
  return Status::ok();
}

}  // namespace

bool probe_stl(const unsigned char* head, size_t n, uint64_t file_size) {
  if (is_binary_size(file_size, head, n)) return true;
  if (n < 6 || std::memcmp(head, "solid", 5) != 0 || !(text::is_space(char(head[5])) || head[5] == '\n')) return false;
  const std::string_view s(reinterpret_cast<const char*>(head), n);
  return s.find("facet") != std::string_view::npos || s.find("endsolid") != std::string_view::npos;
}

Status read_stl(const std::string& path, const std::string& stem, MeshInput& mesh) {
  auto st = GzStream::open(path);
  if (!st) return st.status();
  StlReader r{**st, path, stem, mesh};
  const uint64_t first_vertex = mesh.positions.size() / 3;
  const unsigned char* head = r.in.peek(84);
  r.fsize = plain_file_size(path);
  // The size rule first: binary files often start with "solid" too.
  const bool binary = head && is_binary_size(r.fsize, head, 84);
  if (binary) {
    SOKUDO_TRY(read_binary(r, head));
  } else {
    SOKUDO_TRY(check_ascii_start(r, head));
    SOKUDO_TRY(read_ascii(r));
  }
  mesh.polygons += r.facets;
  mesh.weld_ranges.push_back({first_vertex, mesh.positions.size() / 3});
  if (!mesh.normals.empty()) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  mesh.bytes_read += r.in.position();
  mesh.format = "stl";
  return Status::ok();
}

}  // namespace sokudo
