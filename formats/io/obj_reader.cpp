// Wavefront OBJ: v (x y z [w], extra colour values ignored), vn, f (v, v/vt, v//vn, v/vt/vn;
// negative indices count back from the latest vertex), o / g start parts. vt, l, p, usemtl,
// mtllib, s and unknown statements are ignored. Faces of any size are triangulated by ear
// clipping. An index of 0 or one beyond the vertices defined so far is an error naming the line.
// Streaming (MeshInput::facet_sink): each triangle goes to the sink with its corners' output
// vertex numbers (the same numbering as the whole read, per file) and normals; only the file's v
// and vn arrays are held, and MeshInput::parts_share_vertices says whether two groups use one
// vertex.
#include <cmath>
#include <memory>
#include <unordered_map>

#include "formats/io/gz_stream.h"
#include "formats/io/mesh_reader.h"
#include "formats/io/mesh_text_parse.h"
#include "formats/io/polygon_triangulator.h"

namespace sokudo {

namespace {

constexpr uint32_t kNoNormal = 0xffffffffu;

// One read_obj call's state, passed by reference through the steps below. v and vn hold the
// file's own arrays; the polygon buffers are reused from face to face so faces do not allocate.
struct ObjReader {
  GzStream& in;
  const std::string& path;
  const std::string& stem;
  MeshInput& mesh;
  size_t first_part = 0;
  uint32_t base_vertex = 0;
  std::vector<float> v, vn;                              // as defined in the file
  std::unordered_map<uint64_t, uint32_t> corner_vertex;  // (v, vn) -> output vertex, when normals exist
  bool with_normals = false;                             // vn lines came before the first face: use them
  bool seen_face = false;
  std::string group;
  std::vector<uint32_t> poly;
  std::vector<float> poly_pos;  // positions of the polygon's corners (for triangulation)
  std::vector<float> corner_normals;
  std::vector<uint32_t> local, tri;
  uint64_t line_no = 0, faces = 0;  // faces of this file (mesh may hold earlier inputs' already)
  // Streaming: the corners' file indices, the output vertices numbered so far, the triangles
  // handed on, and per output vertex the part (1-based in this file) that used it first.
  bool streaming = false;
  std::vector<uint32_t> poly_v, poly_n;
  uint32_t next_vertex = 0;
  uint64_t streamed = 0;
  std::vector<uint32_t> vertex_part;

  Status fail(const std::string& why) const {
    return error(ErrorCode::kFormat, path + ":" + std::to_string(line_no) + ": " + why);
  }
};

// Resolves one 1-based (or negative: counted back from the latest) index t among the count
// defined so far into a 0-based out; `what` ("vertex" / "normal") names it in errors.
Status resolve(const ObjReader& r, std::string_view t, size_t count, const char* what, uint32_t& out) {
  long long k = 0;
  if (!text::parse_number(t, k)) return r.fail(std::string("bad ") + what + " index '" + std::string(t) + "'");
  long long idx = k > 0 ? k - 1 : (long long)count + k;
  if (k == 0 || idx < 0 || idx >= (long long)count) {
    const char* noun =
        std::string(what) == "vertex" ? (count == 1 ? "vertex" : "vertices") : (count == 1 ? "normal" : "normals");
    return r.fail(std::string(what) + " index " + std::string(t) + " out of range (" + std::to_string(count) + " " +
                  noun + " defined so far)");
  }
  out = uint32_t(idx);
  return Status::ok();
}

// Parses the x y z of a "v" or "vn" line (s: what follows the keyword; a w or colour values after
// them are ignored) and appends them to v or vn. Coordinates must be finite.
Status read_coords(ObjReader& r, std::string_view kw, std::string_view s) {
  float xyz[3];
  for (int a = 0; a < 3; ++a) {
    const std::string_view t = text::token(s);
    if (!text::parse_number(t, xyz[a])) {
      return r.fail(std::string(kw == "v" ? "vertex " : "normal ") +
                    std::to_string((kw == "v" ? r.v.size() : r.vn.size()) / 3 + 1) + ": bad coordinate '" +
                    std::string(t) + "'");
    }
    if (!std::isfinite(xyz[a])) {
      return r.fail(std::string(kw == "v" ? "vertex " : "normal ") +
                    std::to_string((kw == "v" ? r.v.size() : r.vn.size()) / 3 + 1) + " has a non-finite coordinate (" +
                    std::string(t) + ")");
    }
  }
  auto& dst = kw == "v" ? r.v : r.vn;
  dst.insert(dst.end(), xyz, xyz + 3);
  return Status::ok();
}

// The output vertex of a corner (vi, ni: 0-based file indices). Without normals the file's
// vertices are appended as they are, at the end; with them every distinct (v, vn) pair becomes
// its own output vertex, appended the first time a face uses it.
uint32_t output_vertex(ObjReader& r, uint32_t vi, uint32_t ni) {
  if (!r.with_normals) return r.base_vertex + vi;
  MeshInput& mesh = r.mesh;
  const uint64_t key = (uint64_t(vi) << 32) | ni;
  if (r.streaming) {
    auto [it, inserted] = r.corner_vertex.try_emplace(key, r.next_vertex);
    r.next_vertex += inserted;
    return it->second;
  }
  auto [it, inserted] = r.corner_vertex.try_emplace(key, uint32_t(mesh.positions.size() / 3));
  if (inserted) {
    mesh.positions.insert(mesh.positions.end(), &r.v[size_t(vi) * 3], &r.v[size_t(vi) * 3] + 3);
    if (ni != kNoNormal)
      mesh.normals.insert(mesh.normals.end(), &r.vn[size_t(ni) * 3], &r.vn[size_t(ni) * 3] + 3);
    else
      mesh.normals.insert(mesh.normals.end(), 3, std::nanf(""));
  }
  return it->second;
}

// Parses the corners of an "f" line (s: what follows the keyword; v, v/vt, v//vn or v/vt/vn each,
// texture indices ignored) into r.poly as output vertices.
Status read_corners(ObjReader& r, std::string_view s) {
  r.poly.clear();
  r.poly_v.clear();
  r.poly_n.clear();
  const size_t nv = r.v.size() / 3, nn = r.vn.size() / 3;
  for (std::string_view t = text::token(s); !t.empty(); t = text::token(s)) {
    const size_t s1 = t.find('/');
    uint32_t vi = 0, ni = kNoNormal;
    SOKUDO_TRY(resolve(r, t.substr(0, s1), nv, "vertex", vi));
    if (s1 != std::string_view::npos) {
      const std::string_view rest = t.substr(s1 + 1);
      const size_t s2 = rest.find('/');
      if (s2 != std::string_view::npos && s2 + 1 < rest.size()) {
        SOKUDO_TRY(resolve(r, rest.substr(s2 + 1), nn, "normal", ni));
      }
    }
    r.poly.push_back(output_vertex(r, vi, ni));
    r.poly_v.push_back(vi);
    r.poly_n.push_back(ni);
  }
  return Status::ok();
}

// Makes the current group's part the last one: a new part when the group changed, unless this
// file's last part holds no triangles yet (then it takes the name).
void open_part(ObjReader& r) {
  MeshInput& mesh = r.mesh;
  if (mesh.parts.size() == r.first_part || mesh.parts.back().name != r.group) {
    if (mesh.parts.size() > r.first_part && mesh.parts.back().triangle_count == 0)
      mesh.parts.back().name = r.group;
    else
      mesh.parts.push_back({r.group, r.streaming ? r.streamed : mesh.triangles.size() / 3, 0});
  }
}

// Streaming: hands the face in r.poly to the sink, triangle by triangle, noting the output
// vertices that two parts use.
Status stream_polygon(ObjReader& r) {
  MeshInput& mesh = r.mesh;
  const size_t n = r.poly.size();
  r.poly_pos.resize(n * 3);
  std::vector<float>& normals = r.corner_normals;
  normals.assign(n * 3, std::nanf(""));
  const uint32_t part = uint32_t(mesh.parts.size() - r.first_part);
  for (size_t i = 0; i < n; ++i) {
    std::copy(&r.v[size_t(r.poly_v[i]) * 3], &r.v[size_t(r.poly_v[i]) * 3] + 3, &r.poly_pos[i * 3]);
    if (r.poly_n[i] != kNoNormal)
      std::copy(&r.vn[size_t(r.poly_n[i]) * 3], &r.vn[size_t(r.poly_n[i]) * 3] + 3, &normals[i * 3]);
    const uint32_t o = r.poly[i] - (r.with_normals ? 0 : r.base_vertex);
    if (r.vertex_part.size() <= o) r.vertex_part.resize(size_t(o) + 1 + r.vertex_part.size() / 2, 0);
    if (r.vertex_part[o] == 0) r.vertex_part[o] = part;
    mesh.parts_share_vertices |= r.vertex_part[o] != part;
  }
  r.tri.clear();
  if (n == 3) {
    r.tri = {0, 1, 2};
  } else {
    r.local.resize(n);
    for (size_t i = 0; i < n; ++i) r.local[i] = uint32_t(i);
    triangulate_polygon(r.local, r.poly_pos.data(), r.tri);
  }
  for (size_t t = 0; t + 2 < r.tri.size(); t += 3) {
    float p[9], nn[9];
    uint32_t v[3];
    for (int k = 0; k < 3; ++k) {
      const uint32_t c = r.tri[t + size_t(k)];
      std::copy(&r.poly_pos[c * 3], &r.poly_pos[c * 3] + 3, p + k * 3);
      std::copy(&normals[c * 3], &normals[c * 3] + 3, nn + k * 3);
      v[k] = r.poly[c] - (r.with_normals ? 0 : r.base_vertex);
    }
    SOKUDO_TRY(mesh.facet_sink({p, v, r.with_normals ? nn : nullptr}, mesh.parts.size() - 1));
    ++mesh.parts.back().triangle_count;
    ++r.streamed;
  }
  return Status::ok();
}

// Appends the triangles of the face in r.poly to the last part.
void add_polygon(ObjReader& r) {
  MeshInput& mesh = r.mesh;
  const std::vector<uint32_t>& poly = r.poly;
  const size_t before = mesh.triangles.size();
  if (poly.size() == 3) {
    mesh.triangles.insert(mesh.triangles.end(), poly.begin(), poly.end());
  } else {
    // Triangulate on local copies of the corner positions: the output arrays may not hold the
    // file's vertices yet (no normals: vertices are appended at the end).
    r.poly_pos.resize(poly.size() * 3);
    r.local.resize(poly.size());
    for (size_t i = 0; i < poly.size(); ++i) {
      const float* src =
          r.with_normals ? &mesh.positions[size_t(poly[i]) * 3] : &r.v[size_t(poly[i] - r.base_vertex) * 3];
      std::copy(src, src + 3, &r.poly_pos[i * 3]);
      r.local[i] = uint32_t(i);
    }
    r.tri.clear();
    triangulate_polygon(r.local, r.poly_pos.data(), r.tri);
    for (uint32_t k : r.tri) mesh.triangles.push_back(poly[k]);
  }
  mesh.parts.back().triangle_count += (mesh.triangles.size() - before) / 3;
}

// Reads an "f" line (s: what follows the keyword). The first face fixes whether the file's
// normals are used: only vn lines before it count.
Status read_face(ObjReader& r, std::string_view s) {
  if (!r.seen_face) {
    r.seen_face = true;
    r.with_normals = !r.vn.empty();
    if (r.with_normals) r.mesh.normals.resize(r.mesh.positions.size(), std::nanf(""));
  }
  SOKUDO_TRY(read_corners(r, s));
  if (r.poly.size() < 3) return r.fail("face with " + std::to_string(r.poly.size()) + " vertices (needs at least 3)");
  ++r.faces;
  open_part(r);
  if (r.streaming) return stream_polygon(r);
  add_polygon(r);
  return Status::ok();
}

}  // namespace

Status read_obj(const std::string& path, const std::string& stem, MeshInput& mesh) {
  auto st = GzStream::open(path);
  if (!st) return st.status();
  ObjReader r{**st, path, stem, mesh};
  r.streaming = bool(mesh.facet_sink);
  r.first_part = mesh.parts.size();
  r.base_vertex = uint32_t(mesh.positions.size() / 3);
  r.group = stem;
  std::string_view line;
  while (r.in.next_line(line)) {
    ++r.line_no;
    std::string_view s = line;
    const std::string_view kw = text::token(s);
    if (kw.empty() || kw[0] == '#') continue;
    if (kw == "v" || kw == "vn") {
      SOKUDO_TRY(read_coords(r, kw, s));
      continue;
    }
    if (kw == "o" || kw == "g") {
      text::skip_space(s);
      while (!s.empty() && text::is_space(s.back())) s.remove_suffix(1);
      r.group = s.empty() ? stem : std::string(s);
      continue;
    }
    if (kw != "f") continue;
    SOKUDO_TRY(read_face(r, s));
  }
  if (!r.in.status().is_ok()) return r.in.status();
  if (!r.with_normals && !r.streaming) mesh.positions.insert(mesh.positions.end(), r.v.begin(), r.v.end());
  // Files without normals next to files with them: NaN marks the ones the converter computes.
  if (!mesh.normals.empty() && !r.streaming) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  if (mesh.parts.size() == r.first_part) mesh.parts.push_back({stem, mesh.triangles.size() / 3, 0});
  mesh.polygons += r.faces;
  mesh.bytes_read += r.in.position();
  mesh.format = mesh.format.empty() ? "obj" : mesh.format;
  mesh.description = "OBJ, " + std::to_string(r.v.size() / 3) + " vertices" +
                     (r.with_normals ? ", " + std::to_string(r.vn.size() / 3) + " normals" : "") + ", " +
                     std::to_string(r.faces) + " faces";
  return Status::ok();
}

}  // namespace sokudo
