// sokudo extract for mesh objects: every triangle of every part back to binary little-endian PLY
// (x y z nx ny nz, triangle faces) or OBJ (o per part, v / vn / f v//vn), with the vertices the
// meshlets repeat merged again (equal decoded position and normal). Published atomically.
#include "tools/mesh_extract.h"

#include <charconv>
#include <cstdio>
#include <cstring>
#include <unordered_map>
#include <vector>

#include "formats/archive/atomic_file.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "tools/vertex_key.h"

namespace sokudo {

namespace {

struct Extracted {
  std::vector<float> vertices;  // x y z nx ny nz
  std::vector<uint32_t> triangles;
  std::vector<std::pair<std::string, size_t>> parts;  // name, first triangle
};

Status gather(const MeshView& v, Extracted& out) {
  std::unordered_map<VertexKey, uint32_t, VertexKeyHash> index;
  index.reserve(size_t(v.params().vertex_count) + 16);
  DecodedPage page;
  std::vector<uint32_t> local;
  for (uint32_t pi = 0; pi < v.parts().size(); ++pi) {
    const auto& part = v.parts()[pi];
    out.parts.push_back({v.part_name(pi), out.triangles.size() / 3});
    for (uint32_t g = part.first_page; g < part.first_page + part.page_count; ++g) {
      SOKUDO_TRY(v.decode_page(g, page, true));
      const auto& pg = v.pages()[g];
      local.resize(pg.vertex_count);
      for (uint32_t i = 0; i < pg.vertex_count; ++i) {
        VertexKey k{};
        page.position(i, k.v);
        page.normal(i, k.v + 3);
        for (float& f : k.v)
          if (f == 0.f) f = 0.f;  // one key for -0 and +0
        auto [it, inserted] = index.try_emplace(k, uint32_t(out.vertices.size() / 6));
        if (inserted) out.vertices.insert(out.vertices.end(), k.v, k.v + 6);
        local[i] = it->second;
      }
      const uint8_t* idx = page.indices();
      for (uint32_t m = pg.first_meshlet; m < pg.first_meshlet + pg.meshlet_count; ++m) {
        const auto& ml = v.meshlets()[m];
        for (uint32_t t = 0; t < ml.triangle_count; ++t)
          for (int k = 0; k < 3; ++k)
            out.triangles.push_back(local[ml.vertex_offset + idx[(size_t(ml.triangle_offset) + t) * 3 + k]]);
      }
    }
  }
  return Status::ok();
}

Status write_ply(const Extracted& e, FILE* f) {
  const size_t nv = e.vertices.size() / 6, nt = e.triangles.size() / 3;
  std::fprintf(
      f,
      "ply\nformat binary_little_endian 1.0\ncomment written by sokudo extract\nelement vertex %zu\n"
      "property float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
      "element face %zu\nproperty list uchar int vertex_indices\nend_header\n",
      nv, nt);
  if (std::fwrite(e.vertices.data(), sizeof(float), e.vertices.size(), f) != e.vertices.size())
    return error(ErrorCode::kIo, "write failed");
  std::vector<unsigned char> buf;
  buf.reserve(13 * 4096);
  for (size_t t = 0; t < nt; ++t) {
    buf.push_back(3);
    const unsigned char* p = reinterpret_cast<const unsigned char*>(&e.triangles[t * 3]);
    buf.insert(buf.end(), p, p + 12);
    if (buf.size() >= 13 * 4096 || t + 1 == nt) {
      if (std::fwrite(buf.data(), 1, buf.size(), f) != buf.size()) return error(ErrorCode::kIo, "write failed");
      buf.clear();
    }
  }
  return Status::ok();
}

Status write_obj(const Extracted& e, FILE* f) {
  std::fprintf(f, "# written by sokudo extract\n");
  const size_t nv = e.vertices.size() / 6, nt = e.triangles.size() / 3;
  std::string line;
  char num[32];
  auto put = [&](float x) {
    const auto r = std::to_chars(num, num + sizeof num, x);  // shortest form that reads back exactly
    line.push_back(' ');
    line.append(num, r.ptr);
  };
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 0; i < nv; ++i) {
      line = pass == 0 ? "v" : "vn";
      for (int k = 0; k < 3; ++k) put(e.vertices[i * 6 + size_t(pass) * 3 + size_t(k)]);
      line.push_back('\n');
      std::fputs(line.c_str(), f);
    }
  }
  size_t part = 0;
  for (size_t t = 0; t < nt; ++t) {
    while (part < e.parts.size() && e.parts[part].second == t) {
      std::fprintf(f, "o %s\n", e.parts[part].first.c_str());
      ++part;
    }
    const uint32_t a = e.triangles[t * 3] + 1, b = e.triangles[t * 3 + 1] + 1, c = e.triangles[t * 3 + 2] + 1;
    std::fprintf(f, "f %u//%u %u//%u %u//%u\n", a, a, b, b, c, c);
  }
  return Status::ok();
}

}  // namespace

int extract_mesh(const Archive& archive, size_t object, const ExtractCommand& cmd) {
  auto v = MeshView::open(archive, object);
  if (!v) {
    print_error(v.status());
    return kExitInput;
  }
  Extracted e;
  Status s = gather(*v, e);
  if (!s.is_ok()) {
    print_error(s);
    return exit_code_for(s, false);
  }
  const bool obj = cmd.output.size() >= 4 && cmd.output.compare(cmd.output.size() - 4, 4, ".obj") == 0;
  TemporaryFile tmp(temporary_name_for(cmd.output));
  FILE* f = std::fopen(tmp.path().c_str(), "wb");
  if (!f) {
    print_error(error(ErrorCode::kIo, cmd.output + ": cannot create " + tmp.path() + ": " + std::strerror(errno)));
    return kExitOutput;
  }
  s = obj ? write_obj(e, f) : write_ply(e, f);
  if (std::fflush(f) != 0 || std::ferror(f)) s = error(ErrorCode::kIo, "write failed");
  if (std::fclose(f) != 0 && s.is_ok()) s = error(ErrorCode::kIo, "close failed");
  if (!s.is_ok()) {
    print_error(error(ErrorCode::kIo, cmd.output + ": " + s.message() + ": " + std::strerror(errno)));
    return kExitOutput;
  }
  s = tmp.publish(cmd.output);
  if (!s.is_ok()) {
    print_error(s);
    return kExitOutput;
  }
  return kExitOk;
}

}  // namespace sokudo
