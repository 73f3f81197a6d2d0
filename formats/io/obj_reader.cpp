// Wavefront OBJ: v (x y z [w], extra colour values ignored), vn, f (v, v/vt, v//vn, v/vt/vn;
// negative indices count back from the latest vertex), o / g start parts. vt, l, p, usemtl,
// mtllib, s and unknown statements are ignored. Faces of any size are triangulated by ear
// clipping. An index of 0 or one beyond the vertices defined so far is an error naming the line.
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

}  // namespace

Status read_obj(const std::string& path, const std::string& stem, MeshInput& mesh) {
  auto st = GzStream::open(path);
  if (!st) return st.status();
  GzStream& in = **st;
  const size_t first_part = mesh.parts.size();
  const uint32_t base_vertex = uint32_t(mesh.positions.size() / 3);
  std::vector<float> v, vn;                 // as defined in the file
  std::unordered_map<uint64_t, uint32_t> corner_vertex;  // (v, vn) -> output vertex, when normals exist
  bool with_normals = false;                // vn lines came before the first face: use them
  bool seen_face = false;
  std::string group = stem;
  std::vector<uint32_t> poly;
  std::vector<float> poly_pos;              // positions of the polygon's corners (for triangulation)
  std::vector<uint32_t> local, tri;
  uint64_t line_no = 0, faces = 0;  // faces of this file (mesh may hold earlier inputs' already)
  std::string_view line;
  auto fail = [&](const std::string& why) { return error(ErrorCode::kFormat, path + ":" + std::to_string(line_no) + ": " + why); };
  auto resolve = [&](std::string_view t, size_t count, const char* what, uint32_t& out) -> Status {
    long long k = 0;
    if (!text::parse_number(t, k)) return fail(std::string("bad ") + what + " index '" + std::string(t) + "'");
    long long idx = k > 0 ? k - 1 : (long long)count + k;
    if (k == 0 || idx < 0 || idx >= (long long)count) {
      return fail(std::string(what) + " index " + std::string(t) + " out of range (" + std::to_string(count) + " " + (std::string(what) == "vertex" ? (count == 1 ? "vertex" : "vertices") : (count == 1 ? "normal" : "normals")) +
                  " defined so far)");
    }
    out = uint32_t(idx);
    return Status::ok();
  };
  while (in.next_line(line)) {
    ++line_no;
    std::string_view s = line;
    const std::string_view kw = text::token(s);
    if (kw.empty() || kw[0] == '#') continue;
    if (kw == "v" || kw == "vn") {
      float xyz[3];
      for (int a = 0; a < 3; ++a) {
        const std::string_view t = text::token(s);
        if (!text::parse_number(t, xyz[a])) {
          return fail(std::string(kw == "v" ? "vertex " : "normal ") + std::to_string((kw == "v" ? v.size() : vn.size()) / 3 + 1) +
                      ": bad coordinate '" + std::string(t) + "'");
        }
        if (!std::isfinite(xyz[a])) {
          return fail(std::string(kw == "v" ? "vertex " : "normal ") + std::to_string((kw == "v" ? v.size() : vn.size()) / 3 + 1) +
                      " has a non-finite coordinate (" + std::string(t) + ")");
        }
      }
      auto& dst = kw == "v" ? v : vn;
      dst.insert(dst.end(), xyz, xyz + 3);
      continue;
    }
    if (kw == "o" || kw == "g") {
      text::skip_space(s);
      while (!s.empty() && text::is_space(s.back())) s.remove_suffix(1);
      group = s.empty() ? stem : std::string(s);
      continue;
    }
    if (kw != "f") continue;
    if (!seen_face) {
      seen_face = true;
      with_normals = !vn.empty();
      if (with_normals) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
    }
    poly.clear();
    const size_t nv = v.size() / 3, nn = vn.size() / 3;
    for (std::string_view t = text::token(s); !t.empty(); t = text::token(s)) {
      const size_t s1 = t.find('/');
      uint32_t vi = 0, ni = kNoNormal;
      SOKUDO_TRY(resolve(t.substr(0, s1), nv, "vertex", vi));
      if (s1 != std::string_view::npos) {
        const std::string_view rest = t.substr(s1 + 1);
        const size_t s2 = rest.find('/');
        if (s2 != std::string_view::npos && s2 + 1 < rest.size()) {
          SOKUDO_TRY(resolve(rest.substr(s2 + 1), nn, "normal", ni));
        }
      }
      uint32_t out;
      if (!with_normals) {
        out = base_vertex + vi;
      } else {
        const uint64_t key = (uint64_t(vi) << 32) | ni;
        auto [it, inserted] = corner_vertex.try_emplace(key, uint32_t(mesh.positions.size() / 3));
        if (inserted) {
          mesh.positions.insert(mesh.positions.end(), &v[size_t(vi) * 3], &v[size_t(vi) * 3] + 3);
          if (ni != kNoNormal) mesh.normals.insert(mesh.normals.end(), &vn[size_t(ni) * 3], &vn[size_t(ni) * 3] + 3);
          else mesh.normals.insert(mesh.normals.end(), 3, std::nanf(""));
        }
        out = it->second;
      }
      poly.push_back(out);
    }
    if (poly.size() < 3) return fail("face with " + std::to_string(poly.size()) + " vertices (needs at least 3)");
    ++faces;
    if (mesh.parts.size() == first_part || mesh.parts.back().name != group) {
      if (mesh.parts.size() > first_part && mesh.parts.back().triangle_count == 0) mesh.parts.back().name = group;
      else mesh.parts.push_back({group, mesh.triangles.size() / 3, 0});
    }
    const size_t before = mesh.triangles.size();
    if (poly.size() == 3) {
      mesh.triangles.insert(mesh.triangles.end(), poly.begin(), poly.end());
    } else {
      // Triangulate on local copies of the corner positions: the output arrays may not hold the
      // file's vertices yet (no normals: vertices are appended at the end).
      poly_pos.resize(poly.size() * 3);
      local.resize(poly.size());
      for (size_t i = 0; i < poly.size(); ++i) {
        const float* src = with_normals ? &mesh.positions[size_t(poly[i]) * 3] : &v[size_t(poly[i] - base_vertex) * 3];
        std::copy(src, src + 3, &poly_pos[i * 3]);
        local[i] = uint32_t(i);
      }
      tri.clear();
      triangulate_polygon(local, poly_pos.data(), tri);
      for (uint32_t k : tri) mesh.triangles.push_back(poly[k]);
    }
    mesh.parts.back().triangle_count += (mesh.triangles.size() - before) / 3;
  }
  if (!in.status().is_ok()) return in.status();
  if (!with_normals) mesh.positions.insert(mesh.positions.end(), v.begin(), v.end());
  // Files without normals next to files with them: NaN marks the ones the converter computes.
  if (!mesh.normals.empty()) mesh.normals.resize(mesh.positions.size(), std::nanf(""));
  if (mesh.parts.size() == first_part) mesh.parts.push_back({stem, mesh.triangles.size() / 3, 0});
  mesh.polygons += faces;
  mesh.bytes_read += in.position();
  mesh.format = mesh.format.empty() ? "obj" : mesh.format;
  mesh.description = "OBJ, " + std::to_string(v.size() / 3) + " vertices" + (with_normals ? ", " + std::to_string(vn.size() / 3) + " normals" : "") +
                     ", " + std::to_string(faces) + " faces";
  return Status::ok();
}

}  // namespace sokudo
