#include "formats/archive/mesh_format.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "formats/archive/brick_codec.h"
#include "formats/archive/checksum.h"

namespace sokudo {

namespace {

uint32_t align16(uint64_t v) { return uint32_t((v + 15) & ~uint64_t(15)); }

float sign_not_zero(float v) { return v >= 0.f ? 1.f : -1.f; }

}  // namespace

PageLayout page_layout(sok::PositionFormat pf, sok::NormalFormat nf, uint32_t vertices, uint32_t triangles) {
  PageLayout l{};
  l.normals_offset = align16(uint64_t(vertices) * position_stride(pf));
  l.indices_offset = align16(uint64_t(l.normals_offset) + uint64_t(vertices) * normal_stride(nf));
  l.size = align16(uint64_t(l.indices_offset) + uint64_t(triangles) * 3);
  return l;
}

void encode_oct16(const float n[3], int16_t out[2]) {
  const float l1 = std::fabs(n[0]) + std::fabs(n[1]) + std::fabs(n[2]);
  float x = 0, y = 0;
  if (l1 > 0 && std::isfinite(l1)) {
    x = n[0] / l1;
    y = n[1] / l1;
    if (n[2] < 0) {
      const float ox = (1.f - std::fabs(y)) * sign_not_zero(x);
      const float oy = (1.f - std::fabs(x)) * sign_not_zero(y);
      x = ox;
      y = oy;
    }
  } else {
    x = 0, y = 0;  // no direction: decodes to +z
  }
  out[0] = int16_t(std::lround(std::clamp(x, -1.f, 1.f) * 32767.f));
  out[1] = int16_t(std::lround(std::clamp(y, -1.f, 1.f) * 32767.f));
}

void decode_oct16(const int16_t in[2], float n[3]) {
  float x = std::max(float(in[0]) / 32767.f, -1.f), y = std::max(float(in[1]) / 32767.f, -1.f);
  const float z = 1.f - std::fabs(x) - std::fabs(y);
  if (z < 0) {
    const float ox = (1.f - std::fabs(y)) * sign_not_zero(x);
    const float oy = (1.f - std::fabs(x)) * sign_not_zero(y);
    x = ox;
    y = oy;
  }
  const float l = std::sqrt(x * x + y * y + z * z);
  n[0] = x / l;
  n[1] = y / l;
  n[2] = z / l;
}

Status relocate_mesh_section(const Archive& from, const sok::SectionRecord& section, std::vector<unsigned char>& table,
                             ArchiveWriter& to) {
  if (section.type != uint32_t(sok::MeshSection::kMeshPages)) return Status::ok();
  if (section.stride != sizeof(sok::MeshPageRecord)) {
    return error(ErrorCode::kFormat, from.where("mesh page table has stride " + std::to_string(section.stride)));
  }
  auto* pages = reinterpret_cast<sok::MeshPageRecord*>(table.data());
  for (uint64_t i = 0; i < section.count; ++i) {
    if (!range_ok(pages[i].offset, pages[i].stored_size, from.file_size())) {
      return error(ErrorCode::kFormat, from.where("mesh page " + std::to_string(i) + " payload outside the file"));
    }
    auto off = to.append_payload(from.data() + pages[i].offset, pages[i].stored_size);
    if (!off) return off.status();
    pages[i].offset = *off;
  }
  return Status::ok();
}

}  // namespace sokudo
