// PLY (Turk's polygon file format): ascii, binary_little_endian and binary_big_endian, gzip
// compressed or not. The vertex element's x, y, z (any numeric type) and optional nx, ny, nz
// are used, other properties skipped; the face element's vertex_indices (or vertex_index) list
// of any length is triangulated, other face properties skipped; other elements are skipped.
#include <sys/stat.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <memory>

#include "formats/io/gz_stream.h"
#include "formats/io/mesh_reader.h"
#include "formats/io/mesh_text_parse.h"
#include "formats/io/polygon_triangulator.h"

namespace sokudo {

namespace {

enum class T : uint8_t { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64, kBad };

T type_of(std::string_view s) {
  if (s == "char" || s == "int8") return T::kI8;
  if (s == "uchar" || s == "uint8") return T::kU8;
  if (s == "short" || s == "int16") return T::kI16;
  if (s == "ushort" || s == "uint16") return T::kU16;
  if (s == "int" || s == "int32") return T::kI32;
  if (s == "uint" || s == "uint32") return T::kU32;
  if (s == "float" || s == "float32") return T::kF32;
  if (s == "double" || s == "float64") return T::kF64;
  return T::kBad;
}

size_t size_of(T t) {
  switch (t) {
    case T::kI8: case T::kU8: return 1;
    case T::kI16: case T::kU16: return 2;
    case T::kI32: case T::kU32: case T::kF32: return 4;
    case T::kF64: return 8;
    default: return 0;
  }
}

struct Property {
  std::string name;
  T type = T::kBad;
  bool list = false;
  T count_type = T::kBad;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
};

// Loads a binary value of type t at p as double, swapping bytes when `swap`.
double load(T t, const unsigned char* p, bool swap) {
  unsigned char b[8];
  const size_t n = size_of(t);
  if (swap) for (size_t i = 0; i < n; ++i) b[i] = p[n - 1 - i];
  else std::memcpy(b, p, n);
  switch (t) {
    case T::kI8: return double(int8_t(b[0]));
    case T::kU8: return double(b[0]);
    case T::kI16: { int16_t v; std::memcpy(&v, b, 2); return v; }
    case T::kU16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
    case T::kI32: { int32_t v; std::memcpy(&v, b, 4); return v; }
    case T::kU32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
    case T::kF32: { float v; std::memcpy(&v, b, 4); return v; }
    case T::kF64: { double v; std::memcpy(&v, b, 8); return v; }
    default: return 0;
  }
}

}  // namespace

bool probe_ply(const unsigned char* head, size_t n, uint64_t) {
  return n >= 4 && std::memcmp(head, "ply", 3) == 0 && (head[3] == '\n' || head[3] == '\r');
}

Status read_ply(const std::string& path, const std::string& stem, MeshInput& mesh) {
  auto st = GzStream::open(path);
  if (!st) return st.status();
  GzStream& in = **st;
  uint64_t line_no = 0;
  auto fail = [&](const std::string& why) { return error(ErrorCode::kFormat, path + ": " + why); };
  auto fail_line = [&](const std::string& why) { return fail("line " + std::to_string(line_no) + ": " + why); };
  std::string_view line;
  if (!in.next_line(line) || line != "ply") return fail("not a PLY file (first line is not 'ply')");
  ++line_no;
  enum { kAscii, kLittle, kBig } format = kAscii;
  bool have_format = false;
  std::vector<Element> elements;
  for (;;) {
    if (!in.next_line(line)) return in.status().is_ok() ? fail("header has no end_header") : in.status();
    ++line_no;
    std::string_view s = line;
    const std::string_view kw = text::token(s);
    if (kw == "end_header") break;
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "format") {
      const std::string_view f = text::token(s);
      if (f == "ascii") format = kAscii;
      else if (f == "binary_little_endian") format = kLittle;
      else if (f == "binary_big_endian") format = kBig;
      else return fail_line("unknown format '" + std::string(f) + "'");
      have_format = true;
    } else if (kw == "element") {
      Element e;
      e.name = std::string(text::token(s));
      if (!text::parse_number(text::token(s), e.count)) return fail_line("bad element count");
      elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (elements.empty()) return fail_line("property before any element");
      Property p;
      std::string_view t = text::token(s);
      if (t == "list") {
        p.list = true;
        p.count_type = type_of(text::token(s));
        t = text::token(s);
        if (p.count_type == T::kBad || p.count_type == T::kF32 || p.count_type == T::kF64) {
          return fail_line("bad list count type");
        }
      }
      p.type = type_of(t);
      p.name = std::string(text::token(s));
      if (p.type == T::kBad || p.name.empty()) return fail_line("bad property '" + std::string(line) + "'");
      elements.back().props.push_back(std::move(p));
    } else {
      return fail_line("unknown header keyword '" + std::string(kw) + "'");
    }
  }
  if (!have_format) return fail("header has no format line");
  const bool swap = (format == kBig) != (std::endian::native == std::endian::big);

  const uint32_t base = uint32_t(mesh.positions.size() / 3);
  uint64_t nverts = 0;
  bool have_vertices = false, have_faces = false, file_normals = false;
  const size_t first_part = mesh.parts.size();
  std::vector<double> vals;
  std::vector<uint32_t> poly, tri;
  uint64_t faces_here = 0;
  for (const Element& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ilist = -1;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const auto& p = e.props[k];
      if (is_vertex && !p.list) {
        if (p.name == "x") ix = int(k);
        else if (p.name == "y") iy = int(k);
        else if (p.name == "z") iz = int(k);
        else if (p.name == "nx") inx = int(k);
        else if (p.name == "ny") iny = int(k);
        else if (p.name == "nz") inz = int(k);
      }
      if (is_face && p.list && (p.name == "vertex_indices" || p.name == "vertex_index") && ilist < 0) ilist = int(k);
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) return fail("vertex element lacks x, y or z");
      have_vertices = true;
      nverts = e.count;
      file_normals = inx >= 0 && iny >= 0 && inz >= 0;
      if (e.count > (uint64_t(1) << 32) - 1 - base) return fail("too many vertices");
      // The header's count is not trusted for memory: reserve at most 1 Mi vertices up front and
      // let the arrays grow with what the file really holds.
      mesh.positions.reserve(mesh.positions.size() + size_t(std::min<uint64_t>(e.count, uint64_t(1) << 20)) * 3);
      if (file_normals) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
    }
    if (is_face) {
      if (ilist < 0) return fail("face element lacks a vertex_indices list");
      if (!have_vertices) return fail("face element comes before the vertex element");
      have_faces = true;
      mesh.parts.push_back({stem, mesh.triangles.size() / 3, 0});
      // One triangle per face as a first guess (saves the copies of doubling growth, which
      // would briefly hold 1.5x the index array); capped so a header cannot claim the memory:
      // a face takes at least 4 bytes of the file (compressed files: of what gzip stores), and
      // never more than 2^28 faces up front.
      struct stat fs{};
      const uint64_t by_file = stat(path.c_str(), &fs) == 0 ? uint64_t(fs.st_size) / 4 : 0;
      const uint64_t guess = std::min<uint64_t>({e.count, uint64_t(1) << 28, std::max<uint64_t>(by_file, uint64_t(1) << 20)});
      mesh.triangles.reserve(mesh.triangles.size() + size_t(guess) * 3);
    }
    // Fixed record size when no list property: lets binary reads take whole records.
    for (uint64_t i = 0; i < e.count; ++i) {
      vals.assign(e.props.size(), 0.0);
      poly.clear();
      if (format == kAscii) {
        if (!in.next_line(line)) {
          return in.status().is_ok() ? fail("ends inside element '" + e.name + "' (item " + std::to_string(i) + " of " + std::to_string(e.count) + ")")
                                     : in.status();
        }
        ++line_no;
        std::string_view s = line;
        for (size_t k = 0; k < e.props.size(); ++k) {
          const auto& p = e.props[k];
          if (p.list) {
            uint64_t n = 0;
            const std::string_view t = text::token(s);
            if (!text::parse_number(t, n)) return fail_line(e.name + " " + std::to_string(i) + ": bad list count '" + std::string(t) + "'");
            for (uint64_t j = 0; j < n; ++j) {
              const std::string_view u = text::token(s);
              double d = 0;
              if (!text::parse_number(u, d)) return fail_line(e.name + " " + std::to_string(i) + ": bad list value '" + std::string(u) + "'");
              if (int(k) == ilist) {
                if (!(d >= 0 && d < double(nverts)) || d != std::floor(d)) {
                  return fail_line("face " + std::to_string(i) + ": vertex index " + std::string(u) + " out of range (" + std::to_string(nverts) + " vertices)");
                }
                poly.push_back(base + uint32_t(d));
              }
            }
          } else {
            const std::string_view t = text::token(s);
            if (!text::parse_number(t, vals[k])) {
              // inf / nan spelt out still parse; anything else is malformed.
              return fail_line(e.name + " " + std::to_string(i) + ": bad value '" + std::string(t) + "' for " + p.name);
            }
          }
        }
      } else {
        for (size_t k = 0; k < e.props.size(); ++k) {
          const auto& p = e.props[k];
          if (p.list) {
            const size_t cs = size_of(p.count_type);
            const unsigned char* c = in.peek(cs);
            if (!c) return in.status().is_ok() ? fail("truncated in " + e.name + " " + std::to_string(i)) : in.status();
            const double nd = load(p.count_type, c, swap);
            if (nd < 0) return fail(e.name + " " + std::to_string(i) + ": negative list length");
            const uint64_t n = uint64_t(nd);
            in.advance(cs);
            const size_t vs = size_of(p.type);
            const unsigned char* d = in.peek(size_t(n) * vs);
            if (!d) return in.status().is_ok() ? fail("truncated in " + e.name + " " + std::to_string(i)) : in.status();
            if (int(k) == ilist) {
              for (uint64_t j = 0; j < n; ++j) {
                const double x = load(p.type, d + j * vs, swap);
                if (!(x >= 0 && x < double(nverts))) {
                  return fail("face " + std::to_string(i) + ": vertex index " + std::to_string((long long)x) + " out of range (" + std::to_string(nverts) + " vertices)");
                }
                poly.push_back(base + uint32_t(x));
              }
            }
            in.advance(size_t(n) * vs);
          } else {
            const size_t vs = size_of(p.type);
            const unsigned char* d = in.peek(vs);
            if (!d) return in.status().is_ok() ? fail("truncated in " + e.name + " " + std::to_string(i) + " of " + std::to_string(e.count)) : in.status();
            vals[k] = load(p.type, d, swap);
            in.advance(vs);
          }
        }
      }
      if (is_vertex) {
        const float xyz[3] = {float(vals[size_t(ix)]), float(vals[size_t(iy)]), float(vals[size_t(iz)])};
        if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2])) {
          return fail((format == kAscii ? "line " + std::to_string(line_no) + ": " : std::string()) + "vertex " +
                      std::to_string(i) + " has a non-finite coordinate");
        }
        mesh.positions.insert(mesh.positions.end(), xyz, xyz + 3);
        if (file_normals) {
          const float n[3] = {float(vals[size_t(inx)]), float(vals[size_t(iny)]), float(vals[size_t(inz)])};
          const bool ok = std::isfinite(n[0]) && std::isfinite(n[1]) && std::isfinite(n[2]);
          for (float c : n) mesh.normals.push_back(ok ? c : std::nanf(""));
        }
      } else if (is_face) {
        if (poly.size() < 3) {
          return fail((format == kAscii ? "line " + std::to_string(line_no) + ": " : std::string()) + "face " +
                      std::to_string(i) + " has " + std::to_string(poly.size()) + " vertices (needs at least 3)");
        }
        ++faces_here;
        const size_t before = mesh.triangles.size();
        triangulate_polygon(poly, mesh.positions.data(), mesh.triangles);
        mesh.parts.back().triangle_count += (mesh.triangles.size() - before) / 3;
      }
    }
  }
  if (!have_faces) return fail("has no face element (point clouds are not meshes)");
  if (!mesh.normals.empty()) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  (void)first_part;
  mesh.polygons += faces_here;
  mesh.bytes_read += in.position();
  mesh.format = "ply";
  mesh.description = std::string("PLY ") + (format == kAscii ? "ascii" : format == kLittle ? "binary little endian" : "binary big endian") +
                     ", " + std::to_string(nverts) + " vertices" + (file_normals ? " with normals" : "") + ", " +
                     std::to_string(faces_here) + " faces";
  return Status::ok();
}

}  // namespace sokudo
