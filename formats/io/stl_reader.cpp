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
  struct stat s{};
  return stat(path.c_str(), &s) == 0 ? uint64_t(s.st_size) : 0;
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
  GzStream& in = **st;
  const uint64_t first_vertex = mesh.positions.size() / 3;
  const unsigned char* head = in.peek(84);
  const uint64_t fsize = plain_file_size(path);
  // The size rule first: binary files often start with "solid" too.
  const bool binary = head && is_binary_size(fsize, head, 84);
  auto fail = [&](const std::string& why) { return error(ErrorCode::kFormat, path + ": " + why); };
  uint64_t facets = 0;
  if (binary) {
    uint32_t count;
    std::memcpy(&count, head + 80, 4);
    if (std::endian::native == std::endian::big) count = __builtin_bswap32(count);
    in.advance(84);
    if (first_vertex + uint64_t(count) * 3 > 0xffffffffull) return fail("too many facets for 32-bit indices");
    mesh.parts.push_back({stem, mesh.triangles.size() / 3, count});
    mesh.positions.reserve(mesh.positions.size() + size_t(count) * 9);
    mesh.triangles.reserve(mesh.triangles.size() + size_t(count) * 3);
    for (uint64_t i = 0; i < count; ++i) {
      const unsigned char* f = in.peek(50);
      if (!f) return in.status().is_ok() ? fail("truncated at facet " + std::to_string(i) + " of " + std::to_string(count)) : in.status();
      float v[9];
      std::memcpy(v, f + 12, 36);
      for (int k = 0; k < 9; ++k) {
        if (!std::isfinite(v[k])) {
          return fail("facet " + std::to_string(i) + " (byte " + std::to_string(84 + i * 50) + ") vertex " + std::to_string(k / 3) +
                      " has a non-finite coordinate");
        }
      }
      const uint32_t b = uint32_t(mesh.positions.size() / 3);
      mesh.positions.insert(mesh.positions.end(), v, v + 9);
      mesh.triangles.insert(mesh.triangles.end(), {b, b + 1, b + 2});
      in.advance(50);
    }
    facets = count;
    mesh.description = "STL binary, " + std::to_string(count) + " facets";
  } else {
    // Not binary by its size. Without "solid" at the start it is not ASCII either: say what the
    // binary reading would have needed (a face count that does not match the file size).
    size_t lead = 0;
    while (head && lead < 84 && text::is_space(char(head[lead]))) ++lead;
    if (head && (lead + 5 > 84 || std::memcmp(head + lead, "solid", 5) != 0)) {
      uint32_t count;
      std::memcpy(&count, head + 80, 4);
      if (std::endian::native == std::endian::big) count = __builtin_bswap32(count);
      return fail("neither ASCII (no 'solid' at the start) nor binary STL: the header's face count " +
                  std::to_string(count) + " needs a file of 84 + 50 x " + std::to_string(count) + " = " +
                  std::to_string(84 + 50 * uint64_t(count)) + " bytes, the file has " + std::to_string(fsize));
    }
    std::string_view line;
    uint64_t line_no = 0;
    auto fail_line = [&](const std::string& why) { return fail("line " + std::to_string(line_no) + ": " + why); };
    bool in_solid = false, in_loop = false;
    int corners = 0;
    float loop[9];
    uint64_t solids = 0;
    while (in.next_line(line)) {
      ++line_no;
      std::string_view s = line;
      const std::string_view kw = text::token(s);
      if (kw.empty()) continue;
      if (kw == "solid") {
        if (in_solid) return fail_line("'solid' inside a solid (missing endsolid)");
        in_solid = true;
        ++solids;
        text::skip_space(s);
        while (!s.empty() && text::is_space(s.back())) s.remove_suffix(1);
        mesh.parts.push_back({s.empty() ? stem : std::string(s), mesh.triangles.size() / 3, 0});
      } else if (kw == "endsolid") {
        if (!in_solid || in_loop) return fail_line("unexpected endsolid");
        in_solid = false;
      } else if (kw == "facet" || kw == "endfacet") {
        if (!in_solid || in_loop) return fail_line("unexpected " + std::string(kw));
      } else if (kw == "outer") {
        if (!in_solid || in_loop) return fail_line("unexpected outer loop");
        in_loop = true;
        corners = 0;
      } else if (kw == "vertex") {
        if (!in_loop) return fail_line("vertex outside a loop");
        if (corners == 3) return fail_line("facet with more than 3 vertices");
        for (int a = 0; a < 3; ++a) {
          const std::string_view t = text::token(s);
          float c;
          if (!text::parse_number(t, c)) return fail_line("bad coordinate '" + std::string(t) + "'");
          if (!std::isfinite(c)) {
            return fail_line("facet " + std::to_string(facets) + " vertex " + std::to_string(corners) + " has a non-finite coordinate (" + std::string(t) + ")");
          }
          loop[corners * 3 + a] = c;
        }
        ++corners;
      } else if (kw == "endloop") {
        if (!in_loop || corners != 3) return fail_line("loop with " + std::to_string(corners) + " vertices (needs 3)");
        in_loop = false;
        if (mesh.positions.size() / 3 + 3 > 0xffffffffull) return fail("too many facets for 32-bit indices");
        const uint32_t b = uint32_t(mesh.positions.size() / 3);
        mesh.positions.insert(mesh.positions.end(), loop, loop + 9);
        mesh.triangles.insert(mesh.triangles.end(), {b, b + 1, b + 2});
        mesh.parts.back().triangle_count++;
        ++facets;
      } else {
        // Binary bytes after a "solid" header land here: show the keyword printable and short.
        std::string shown;
        for (char c : kw.substr(0, 32)) shown += (c >= 0x20 && c < 0x7f) ? c : '?';
        return fail_line("unknown keyword '" + shown + "'" +
                         (fsize < 84 ? "" : " (not binary STL either: the size does not match 84 + 50 x the face count)"));
      }
    }
    if (!in.status().is_ok()) return in.status();
    if (in_loop || in_solid) {
      // A missing final endsolid is common and harmless; a cut-off facet is not.
      if (in_loop) return fail("ends inside a facet (truncated?)");
    }
    if (solids == 0) return fail("no solid found");
    if (facets == 0) {
      return fail("no facets: neither a binary STL (the size is not 84 + 50 x count) nor an ASCII one with facets");
    }
    mesh.description = "STL ascii, " + std::to_string(solids) + " solid" + (solids == 1 ? "" : "s") + ", " + std::to_string(facets) + " facets";
  }
  mesh.polygons += facets;
  mesh.weld_ranges.push_back({first_vertex, mesh.positions.size() / 3});
  if (!mesh.normals.empty()) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  mesh.bytes_read += in.position();
  mesh.format = "stl";
  return Status::ok();
}

}  // namespace sokudo
