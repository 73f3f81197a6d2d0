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
    case T::kI8:
    case T::kU8:
      return 1;
    case T::kI16:
    case T::kU16:
      return 2;
    case T::kI32:
    case T::kU32:
    case T::kF32:
      return 4;
    case T::kF64:
      return 8;
    default:
      return 0;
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
  if (swap)
    for (size_t i = 0; i < n; ++i) b[i] = p[n - 1 - i];
  else
    std::memcpy(b, p, n);
  switch (t) {
    case T::kI8:
      return double(int8_t(b[0]));
    case T::kU8:
      return double(b[0]);
    case T::kI16: {
      int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case T::kU16: {
      uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case T::kI32: {
      int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case T::kU32: {
      uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case T::kF32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case T::kF64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
    default:
      return 0;
  }
}

enum class Format : uint8_t { kAscii, kLittle, kBig };

// Where the properties the reader uses sit in an element's records (-1: absent).
struct Layout {
  bool is_vertex = false, is_face = false;
  int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ilist = -1;
};

// One read_ply call's state, passed by reference through the steps below: the stream and what
// error messages name (path, line), the header's format, and the vertex / face bookkeeping that
// spans elements. vals and poly are reused from item to item so the body loops do not allocate.
struct PlyReader {
  GzStream& in;
  const std::string& path;
  MeshInput& mesh;
  uint64_t line_no = 0;
  Format format = Format::kAscii;
  bool swap = false;    // binary byte order differs from the machine's
  uint32_t base = 0;    // the file's first vertex in mesh (earlier inputs come first)
  uint64_t nverts = 0;  // the vertex element's count: the range face indices must fall in
  bool have_vertices = false, have_faces = false, file_normals = false;
  uint64_t faces_here = 0;
  std::vector<double> vals;    // the current item's scalar properties, by property index
  std::vector<uint32_t> poly;  // the current face's corners, as mesh vertex indices
  std::vector<uint32_t> tris;  // streaming: the current face's triangles

  Status fail(const std::string& why) const { return error(ErrorCode::kFormat, path + ": " + why); }
  Status fail_line(const std::string& why) const { return fail("line " + std::to_string(line_no) + ": " + why); }
};

// Parses one "property [list <count type>] <type> <name>" header line (s is what follows the
// keyword) into e. List counts must be integers: they size what follows.
Status parse_property(const PlyReader& r, std::string_view line, std::string_view s, Element& e) {
  Property p;
  std::string_view t = text::token(s);
  if (t == "list") {
    p.list = true;
    p.count_type = type_of(text::token(s));
    t = text::token(s);
    if (p.count_type == T::kBad || p.count_type == T::kF32 || p.count_type == T::kF64) {
      return r.fail_line("bad list count type");
    }
  }
  p.type = type_of(t);
  p.name = std::string(text::token(s));
  if (p.type == T::kBad || p.name.empty()) return r.fail_line("bad property '" + std::string(line) + "'");
  e.props.push_back(std::move(p));
  return Status::ok();
}

// Reads the header, "ply" to end_header: the format and every element with its properties. Only
// the syntax is checked here; which elements and properties the mesh needs is read_element's call.
Status read_header(PlyReader& r, std::vector<Element>& elements) {
  std::string_view line;
  if (!r.in.next_line(line) || line != "ply") return r.fail("not a PLY file (first line is not 'ply')");
  ++r.line_no;
  bool have_format = false;
  for (;;) {
    if (!r.in.next_line(line)) return r.in.status().is_ok() ? r.fail("header has no end_header") : r.in.status();
    ++r.line_no;
    std::string_view s = line;
    const std::string_view kw = text::token(s);
    if (kw == "end_header") break;
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "format") {
      const std::string_view f = text::token(s);
      if (f == "ascii")
        r.format = Format::kAscii;
      else if (f == "binary_little_endian")
        r.format = Format::kLittle;
      else if (f == "binary_big_endian")
        r.format = Format::kBig;
      else
        return r.fail_line("unknown format '" + std::string(f) + "'");
      have_format = true;
    } else if (kw == "element") {
      Element e;
      e.name = std::string(text::token(s));
      if (!text::parse_number(text::token(s), e.count)) return r.fail_line("bad element count");
      elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (elements.empty()) return r.fail_line("property before any element");
      SOKUDO_TRY(parse_property(r, line, s, elements.back()));
    } else {
      return r.fail_line("unknown header keyword '" + std::string(kw) + "'");
    }
  }
  if (!have_format) return r.fail("header has no format line");
  r.swap = (r.format == Format::kBig) != (std::endian::native == std::endian::big);
  return Status::ok();
}

// Finds the properties the reader uses: a vertex element's scalar x, y, z, nx, ny, nz (the last
// of each name wins) and a face element's first vertex_indices / vertex_index list.
Layout layout_of(const Element& e) {
  Layout l;
  l.is_vertex = e.name == "vertex";
  l.is_face = e.name == "face";
  for (size_t k = 0; k < e.props.size(); ++k) {
    const auto& p = e.props[k];
    if (l.is_vertex && !p.list) {
      if (p.name == "x")
        l.ix = int(k);
      else if (p.name == "y")
        l.iy = int(k);
      else if (p.name == "z")
        l.iz = int(k);
      else if (p.name == "nx")
        l.inx = int(k);
      else if (p.name == "ny")
        l.iny = int(k);
      else if (p.name == "nz")
        l.inz = int(k);
    }
    if (l.is_face && p.list && (p.name == "vertex_indices" || p.name == "vertex_index") && l.ilist < 0) {
      l.ilist = int(k);
    }
  }
  return l;
}

// Checks a vertex element before its body and sizes the arrays for it. The count must leave
// every vertex a 32-bit index after the ones earlier inputs added.
Status begin_vertices(PlyReader& r, const Element& e, const Layout& l) {
  if (l.ix < 0 || l.iy < 0 || l.iz < 0) return r.fail("vertex element lacks x, y or z");
  r.have_vertices = true;
  r.nverts = e.count;
  r.file_normals = l.inx >= 0 && l.iny >= 0 && l.inz >= 0;
  if (e.count > (uint64_t(1) << 32) - 1 - r.base) return r.fail("too many vertices");
  // The header's count is not trusted for memory: reserve at most 1 Mi vertices up front and
  // let the arrays grow with what the file really holds.
  MeshInput& mesh = r.mesh;
  mesh.positions.reserve(mesh.positions.size() + size_t(std::min<uint64_t>(e.count, uint64_t(1) << 20)) * 3);
  if (r.file_normals) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  return Status::ok();
}

// Checks a face element before its body (its indices need the vertex element read first), opens
// the file's part and reserves the triangles.
Status begin_faces(PlyReader& r, const Element& e, const Layout& l, const std::string& stem) {
  if (l.ilist < 0) return r.fail("face element lacks a vertex_indices list");
  if (!r.have_vertices) return r.fail("face element comes before the vertex element");
  r.have_faces = true;
  MeshInput& mesh = r.mesh;
  mesh.parts.push_back({stem, mesh.triangles.size() / 3, 0});
  // One triangle per face as a first guess (saves the copies of doubling growth, which
  // would briefly hold 1.5x the index array); capped so a header cannot claim the memory:
  // a face takes at least 4 bytes of the file (compressed files: of what gzip stores), and
  // never more than 2^28 faces up front.
  struct stat fs {};
  const uint64_t by_file = stat(r.path.c_str(), &fs) == 0 ? uint64_t(fs.st_size) / 4 : 0;
  const uint64_t guess =
      std::min<uint64_t>({e.count, uint64_t(1) << 28, std::max<uint64_t>(by_file, uint64_t(1) << 20)});
  if (!mesh.facet_sink) mesh.triangles.reserve(mesh.triangles.size() + size_t(guess) * 3);
  if (mesh.facet_sink && mesh.faces_begin) return mesh.faces_begin(e.count);
  return Status::ok();
}

// Reads item i of element e from its ASCII line: scalars into r.vals, and the corners of the list
// at ilist (a face's vertex_indices) into r.poly. Indices are checked against the vertex count as
// they are read, so an error names the line; other lists are parsed and dropped.
Status read_ascii_item(PlyReader& r, const Element& e, int ilist, uint64_t i) {
  std::string_view line;
  if (!r.in.next_line(line)) {
    return r.in.status().is_ok() ? r.fail("ends inside element '" + e.name + "' (item " + std::to_string(i) + " of " +
                                          std::to_string(e.count) + ")")
                                 : r.in.status();
  }
  ++r.line_no;
  std::string_view s = line;
  for (size_t k = 0; k < e.props.size(); ++k) {
    const auto& p = e.props[k];
    if (p.list) {
      uint64_t n = 0;
      const std::string_view t = text::token(s);
      if (!text::parse_number(t, n)) {
        return r.fail_line(e.name + " " + std::to_string(i) + ": bad list count '" + std::string(t) + "'");
      }
      for (uint64_t j = 0; j < n; ++j) {
        const std::string_view u = text::token(s);
        double d = 0;
        if (!text::parse_number(u, d)) {
          return r.fail_line(e.name + " " + std::to_string(i) + ": bad list value '" + std::string(u) + "'");
        }
        if (int(k) == ilist) {
          if (!(d >= 0 && d < double(r.nverts)) || d != std::floor(d)) {
            return r.fail_line("face " + std::to_string(i) + ": vertex index " + std::string(u) + " out of range (" +
                               std::to_string(r.nverts) + " vertices)");
          }
          r.poly.push_back(r.base + uint32_t(d));
        }
      }
    } else {
      const std::string_view t = text::token(s);
      if (!text::parse_number(t, r.vals[k])) {
        // inf / nan spelt out still parse; anything else is malformed.
        return r.fail_line(e.name + " " + std::to_string(i) + ": bad value '" + std::string(t) + "' for " + p.name);
      }
    }
  }
  return Status::ok();
}

// Reads item i of element e from the binary body, as read_ascii_item does: one peek per scalar,
// and per list one for its count and one for all its values.
Status read_binary_item(PlyReader& r, const Element& e, int ilist, uint64_t i) {
  GzStream& in = r.in;
  for (size_t k = 0; k < e.props.size(); ++k) {
    const auto& p = e.props[k];
    if (p.list) {
      const size_t cs = size_of(p.count_type);
      const unsigned char* c = in.peek(cs);
      if (!c) return in.status().is_ok() ? r.fail("truncated in " + e.name + " " + std::to_string(i)) : in.status();
      const double nd = load(p.count_type, c, r.swap);
      if (nd < 0) return r.fail(e.name + " " + std::to_string(i) + ": negative list length");
      const uint64_t n = uint64_t(nd);
      in.advance(cs);
      const size_t vs = size_of(p.type);
      const unsigned char* d = in.peek(size_t(n) * vs);
      if (!d) return in.status().is_ok() ? r.fail("truncated in " + e.name + " " + std::to_string(i)) : in.status();
      if (int(k) == ilist) {
        for (uint64_t j = 0; j < n; ++j) {
          const double x = load(p.type, d + j * vs, r.swap);
          if (!(x >= 0 && x < double(r.nverts))) {
            return r.fail("face " + std::to_string(i) + ": vertex index " + std::to_string((long long)x) +
                          " out of range (" + std::to_string(r.nverts) + " vertices)");
          }
          r.poly.push_back(r.base + uint32_t(x));
        }
      }
      in.advance(size_t(n) * vs);
    } else {
      const size_t vs = size_of(p.type);
      const unsigned char* d = in.peek(vs);
      if (!d) {
        return in.status().is_ok()
                   ? r.fail("truncated in " + e.name + " " + std::to_string(i) + " of " + std::to_string(e.count))
                   : in.status();
      }
      r.vals[k] = load(p.type, d, r.swap);
      in.advance(vs);
    }
  }
  return Status::ok();
}

// Appends vertex i (its values in r.vals) to the mesh. Coordinates must be finite; a normal with
// a non-finite component is stored as NaN, which leaves it for the converter to compute.
Status add_vertex(PlyReader& r, const Layout& l, uint64_t i) {
  const std::vector<double>& vals = r.vals;
  const float xyz[3] = {float(vals[size_t(l.ix)]), float(vals[size_t(l.iy)]), float(vals[size_t(l.iz)])};
  if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2])) {
    return r.fail((r.format == Format::kAscii ? "line " + std::to_string(r.line_no) + ": " : std::string()) +
                  "vertex " + std::to_string(i) + " has a non-finite coordinate");
  }
  r.mesh.positions.insert(r.mesh.positions.end(), xyz, xyz + 3);
  if (r.file_normals) {
    const float n[3] = {float(vals[size_t(l.inx)]), float(vals[size_t(l.iny)]), float(vals[size_t(l.inz)])};
    const bool ok = std::isfinite(n[0]) && std::isfinite(n[1]) && std::isfinite(n[2]);
    for (float c : n) r.mesh.normals.push_back(ok ? c : std::nanf(""));
  }
  return Status::ok();
}

// Triangulates the face in r.poly and hands each triangle to the mesh's facet sink.
Status stream_face(PlyReader& r) {
  MeshInput& mesh = r.mesh;
  r.tris.clear();
  triangulate_polygon(r.poly, mesh.positions.data(), r.tris);
  mesh.parts.back().triangle_count += r.tris.size() / 3;
  for (size_t t = 0; t < r.tris.size(); t += 3) {
    float p[9], n[9];
    uint32_t v[3];
    for (int k = 0; k < 3; ++k) {
      v[k] = r.tris[t + k] - r.base;
      std::memcpy(p + k * 3, &mesh.positions[size_t(r.tris[t + k]) * 3], 12);
      if (r.file_normals) std::memcpy(n + k * 3, &mesh.normals[size_t(r.tris[t + k]) * 3], 12);
    }
    SOKUDO_TRY(mesh.facet_sink({p, v, r.file_normals ? n : nullptr}, mesh.parts.size() - 1));
  }
  return Status::ok();
}

// Triangulates face i (its corners in r.poly) into the file's part.
Status add_face(PlyReader& r, uint64_t i) {
  if (r.poly.size() < 3) {
    return r.fail((r.format == Format::kAscii ? "line " + std::to_string(r.line_no) + ": " : std::string()) + "face " +
                  std::to_string(i) + " has " + std::to_string(r.poly.size()) + " vertices (needs at least 3)");
  }
  ++r.faces_here;
  MeshInput& mesh = r.mesh;
  if (mesh.facet_sink) return stream_face(r);
  const size_t before = mesh.triangles.size();
  triangulate_polygon(r.poly, mesh.positions.data(), mesh.triangles);
  mesh.parts.back().triangle_count += (mesh.triangles.size() - before) / 3;
  return Status::ok();
}

// Reads element e's body: every item is parsed (elements the mesh does not use still have to be
// stepped over), vertices and faces are added to the mesh.
Status read_element(PlyReader& r, const Element& e, const std::string& stem) {
  const Layout l = layout_of(e);
  if (l.is_vertex) SOKUDO_TRY(begin_vertices(r, e, l));
  if (l.is_face) SOKUDO_TRY(begin_faces(r, e, l, stem));
  // Fixed record size when no list property: lets binary reads take whole records.
  for (uint64_t i = 0; i < e.count; ++i) {
    r.vals.assign(e.props.size(), 0.0);
    r.poly.clear();
    if (r.format == Format::kAscii)
      SOKUDO_TRY(read_ascii_item(r, e, l.ilist, i));
    else
      SOKUDO_TRY(read_binary_item(r, e, l.ilist, i));
    if (l.is_vertex)
      SOKUDO_TRY(add_vertex(r, l, i));
    else if (l.is_face)
      SOKUDO_TRY(add_face(r, i));
  }
  return Status::ok();
}

}  // namespace

bool probe_ply(const unsigned char* head, size_t n, uint64_t) {
  return n >= 4 && std::memcmp(head, "ply", 3) == 0 && (head[3] == '\n' || head[3] == '\r');
}

Status read_ply(const std::string& path, const std::string& stem, MeshInput& mesh) {
  auto st = GzStream::open(path);
  if (!st) return st.status();
  PlyReader r{**st, path, mesh};
  std::vector<Element> elements;
  SOKUDO_TRY(read_header(r, elements));
  r.base = uint32_t(mesh.positions.size() / 3);
  for (const Element& e : elements) SOKUDO_TRY(read_element(r, e, stem));
  if (!r.have_faces) return r.fail("has no face element (point clouds are not meshes)");
  if (!mesh.normals.empty()) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  mesh.polygons += r.faces_here;
  mesh.bytes_read += r.in.position();
  mesh.format = "ply";
  const char* format = r.format == Format::kAscii    ? "ascii"
                       : r.format == Format::kLittle ? "binary little endian"
                                                     : "binary big endian";
  mesh.description = std::string("PLY ") + format + ", " + std::to_string(r.nverts) + " vertices" +
                     (r.file_normals ? " with normals" : "") + ", " + std::to_string(r.faces_here) + " faces";
  return Status::ok();
}

}  // namespace sokudo
