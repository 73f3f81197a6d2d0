#include "formats/archive/mesh_view.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"

namespace sokudo {

void DecodedPage::position(uint32_t v, float out[3]) const {
  if (position_format == sok::PositionFormat::kQ16) {
    uint16_t q[4];
    std::memcpy(q, bytes.data() + size_t(v) * 8, sizeof q);
    for (int a = 0; a < 3; ++a) out[a] = record->box_min[a] + float(q[a]) * record->q_scale[a];
  } else {
    std::memcpy(out, bytes.data() + size_t(v) * 12, 12);
  }
}

void DecodedPage::normal(uint32_t v, float out[3]) const {
  const unsigned char* base = bytes.data() + record->normals_offset;
  if (normal_format == sok::NormalFormat::kOct16) {
    int16_t q[2];
    std::memcpy(q, base + size_t(v) * 4, sizeof q);
    decode_oct16(q, out);
  } else {
    std::memcpy(out, base + size_t(v) * 12, 12);
  }
}

std::string MeshView::part_name(uint32_t part) const {
  const auto& p = parts_[part];
  return std::string(p.name, strnlen(p.name, sizeof p.name));
}

namespace {

Status mesh_fail(const MeshView& v, const std::string& why) {
  return error(ErrorCode::kFormat,
               v.archive().where("mesh '" + v.archive().object_name(v.object_index()) + "': " + why));
}

// Parts tile pages and meshlets in order, and their triangles add up to the mesh's.
Status check_parts(const MeshView& v) {
  const auto& p = v.params();
  uint64_t next_page = 0, next_meshlet = 0, triangles = 0;
  for (uint32_t i = 0; i < p.part_count; ++i) {
    const auto& pr = v.parts()[i];
    if (pr.first_page != next_page || pr.first_meshlet != next_meshlet ||
        uint64_t(pr.first_page) + pr.page_count > p.page_count ||
        uint64_t(pr.first_meshlet) + pr.meshlet_count > p.meshlet_count) {
      return mesh_fail(v, "part " + std::to_string(i) + ": page or meshlet range out of order or out of range");
    }
    next_page += pr.page_count;
    next_meshlet += pr.meshlet_count;
    triangles += pr.triangle_count;
  }
  if (next_page != p.page_count || next_meshlet != p.meshlet_count)
    return mesh_fail(v, "parts do not cover every page and meshlet");
  if (triangles != p.triangle_count) return mesh_fail(v, "part triangle counts do not add up to the mesh's");
  return Status::ok();
}

// Page g's record: codec, part, meshlet range (continuing at next_meshlet), layout, payload.
Status check_page(const MeshView& v, uint32_t g, uint64_t& next_meshlet) {
  const auto& p = v.params();
  const auto& pg = v.pages()[g];
  const std::string at = "page " + std::to_string(g);
  if (pg.codec > 1) return mesh_fail(v, at + ": unknown codec");
  if (pg.part >= p.part_count || g < v.parts()[pg.part].first_page ||
      g >= v.parts()[pg.part].first_page + v.parts()[pg.part].page_count) {
    return mesh_fail(v, at + ": part index does not match the part table");
  }
  if (pg.first_meshlet != next_meshlet || pg.meshlet_count == 0 ||
      uint64_t(pg.first_meshlet) + pg.meshlet_count > p.meshlet_count) {
    return mesh_fail(v, at + ": meshlet range out of order or out of range");
  }
  next_meshlet += pg.meshlet_count;
  // page_layout's offsets are 32-bit: a page whose arrays would not fit is refused before
  // its layout is compared (a wrapped layout could otherwise match and undersize the page).
  if (uint64_t(pg.vertex_count) * 24 + uint64_t(pg.triangle_count) * 3 + 48 > UINT32_MAX) {
    return mesh_fail(v, at + ": " + std::to_string(pg.vertex_count) + " vertices / " +
                            std::to_string(pg.triangle_count) + " triangles do not fit one page");
  }
  const PageLayout lay = page_layout(sok::PositionFormat(p.position_format), sok::NormalFormat(p.normal_format),
                                     pg.vertex_count, pg.triangle_count);
  if (pg.normals_offset != lay.normals_offset || pg.indices_offset != lay.indices_offset ||
      pg.decoded_size != lay.size) {
    return mesh_fail(v, at + ": layout offsets do not match its vertex and triangle counts");
  }
  if (pg.offset % sok::kPayloadAlignment != 0 || pg.offset < sok::kPayloadAlignment ||
      !range_ok(pg.offset, pg.stored_size, v.archive().header().toc_offset)) {
    return mesh_fail(v, at + ": payload at offset " + std::to_string(pg.offset) + " size " +
                            std::to_string(pg.stored_size) + " lies outside the payload area or is misaligned");
  }
  if (pg.codec == uint8_t(sok::Codec::kNone) && pg.stored_size != pg.decoded_size) {
    return mesh_fail(v, at + ": raw payload size differs from its decoded size");
  }
  return Status::ok();
}

// Page g's meshlets: indices, limits, and vertex / triangle ranges tiling the page.
Status check_page_meshlets(const MeshView& v, uint32_t g, uint64_t& vert_total, uint64_t& tri_total) {
  const auto& p = v.params();
  const auto& pg = v.pages()[g];
  uint32_t vo = 0, to = 0;
  for (uint32_t m = pg.first_meshlet; m < pg.first_meshlet + pg.meshlet_count; ++m) {
    const auto& ml = v.meshlets()[m];
    const std::string mw = "meshlet " + std::to_string(m);
    if (ml.page != g || ml.part != pg.part) return mesh_fail(v, mw + ": page or part index does not match its page");
    if (ml.vertex_count < 1 || ml.vertex_count > p.max_vertices || ml.triangle_count < 1 ||
        ml.triangle_count > p.max_triangles) {
      return mesh_fail(v, mw + ": " + std::to_string(ml.vertex_count) + " vertices / " +
                              std::to_string(ml.triangle_count) + " triangles exceed the limits " +
                              std::to_string(p.max_vertices) + " / " + std::to_string(p.max_triangles));
    }
    if (ml.vertex_offset != vo || ml.triangle_offset != to)
      return mesh_fail(v, mw + ": vertex or triangle range out of order");
    vo += ml.vertex_count;
    to += ml.triangle_count;
    if (!(ml.radius >= 0) || !std::isfinite(ml.radius))
      return mesh_fail(v, mw + ": bounding sphere radius is not finite");
  }
  if (vo != pg.vertex_count || to != pg.triangle_count)
    return mesh_fail(v, "page " + std::to_string(g) + ": meshlet counts do not add up to the page's");
  tri_total += to;
  vert_total += vo;
  return Status::ok();
}

}  // namespace

Result<MeshView> MeshView::open(const Archive& archive, size_t object) {
  MeshView v;
  v.archive_ = &archive;
  v.object_ = object;
  const auto& rec = archive.object(object);
  const std::string name = archive.object_name(object);
  auto fail = [&](const std::string& why) {
    return error(ErrorCode::kFormat, archive.where("mesh '" + name + "': " + why));
  };
  if (rec.kind != uint32_t(sok::ObjectKind::kMesh)) return fail("object is not a mesh");
  std::memcpy(&v.params_, rec.params, sizeof v.params_);
  const auto& p = v.params_;
  if (p.position_format > 1 || p.normal_format > 1 || p.normal_source > 2 || p.codec > 1) {
    return fail("unknown position, normal or codec format");
  }
  if (p.max_vertices < 3 || p.max_vertices > sok::kMeshMaxVertices || p.max_triangles < 1 ||
      p.max_triangles > sok::kMeshMaxTriangles) {
    return fail("meshlet limits out of range");
  }
  auto table = [&](sok::MeshSection type, uint32_t stride, uint64_t count, const char* what) -> Result<uint32_t> {
    auto s = archive.object_sections(object, uint32_t(type));
    if (s.size() != 1) return fail(std::string("needs exactly one ") + what + " table");
    const auto& sec = archive.sections()[s[0]];
    if (sec.stride != stride || sec.count != count) {
      return fail(std::string(what) + " table has stride " + std::to_string(sec.stride) + " and " +
                  std::to_string(sec.count) + " records, expected " + std::to_string(stride) + " and " +
                  std::to_string(count));
    }
    return s[0];
  };
  auto ps = table(sok::MeshSection::kMeshParts, sizeof(sok::MeshPartRecord), p.part_count, "part");
  if (!ps) return ps.status();
  auto gs = table(sok::MeshSection::kMeshPages, sizeof(sok::MeshPageRecord), p.page_count, "page");
  if (!gs) return gs.status();
  auto ms = table(sok::MeshSection::kMeshlets, sizeof(sok::MeshletRecord), p.meshlet_count, "meshlet");
  if (!ms) return ms.status();
  v.parts_ = archive.section_as<sok::MeshPartRecord>(*ps);
  v.pages_ = archive.section_as<sok::MeshPageRecord>(*gs);
  v.meshlets_ = archive.section_as<sok::MeshletRecord>(*ms);

  SOKUDO_TRY(check_parts(v));
  // Pages tile meshlets; every payload inside the file.
  uint64_t next_meshlet = 0, tri_total = 0, vert_total = 0;
  for (uint32_t g = 0; g < p.page_count; ++g) {
    SOKUDO_TRY(check_page(v, g, next_meshlet));
    SOKUDO_TRY(check_page_meshlets(v, g, vert_total, tri_total));
  }
  if (tri_total != p.triangle_count || vert_total != p.meshlet_vertex_count) {
    return fail("page counts do not add up to the mesh's triangle and vertex counts");
  }
  return v;
}

Status MeshView::decode_page(uint32_t page, DecodedPage& out, bool verify_checksum) const {
  assert(page < pages_.size());
  const auto& pg = pages_[page];
  const std::string what =
      archive_->where("mesh '" + archive_->object_name(object_) + "' page " + std::to_string(page));
  const unsigned char* src = archive_->data() + pg.offset;
  if (verify_checksum && checksum64(src, pg.stored_size) != pg.checksum) {
    return error(ErrorCode::kChecksum, what + " (offset " + std::to_string(pg.offset) + "): payload checksum mismatch");
  }
  out.record = &pg;
  out.position_format = sok::PositionFormat(params_.position_format);
  out.normal_format = sok::NormalFormat(params_.normal_format);
  out.bytes.resize(pg.decoded_size);
  SOKUDO_TRY(decode_payload(sok::Codec(pg.codec), src, pg.stored_size, out.bytes.data(), pg.decoded_size, what));
  const uint8_t* idx = out.indices();
  for (uint32_t m = pg.first_meshlet; m < pg.first_meshlet + pg.meshlet_count; ++m) {
    const auto& ml = meshlets_[m];
    const uint8_t* t = idx + size_t(ml.triangle_offset) * 3;
    for (uint32_t i = 0; i < uint32_t(ml.triangle_count) * 3; ++i) {
      if (t[i] >= ml.vertex_count) {
        return error(ErrorCode::kFormat, what + " meshlet " + std::to_string(m) + " triangle " + std::to_string(i / 3) +
                                             ": local index " + std::to_string(t[i]) + " >= vertex count " +
                                             std::to_string(ml.vertex_count));
      }
    }
  }
  return Status::ok();
}

}  // namespace sokudo
