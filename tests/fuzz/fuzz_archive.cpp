// Fuzz target: archive open and directory validation (Archive::open, VolumeView::open,
// MeshView::open), then a bounded number of brick decodes and a region read through the
// validated volume views, and page decodes through the validated mesh views. Compiled twice
// (tests/fuzz/CMakeLists.txt): `archive` starts from volume archives, `mesh_tables` from mesh
// archives (parts, pages and meshlet tables).
//
// Input: one mode byte, then the file. Mode bit 0 set: before writing the file, the target
// recomputes every checksum it can find (brick payloads, sections, table of contents, header)
// so mutations get past the checksums and reach the structural checks behind them; bit 1 also
// sets the header's file_size to the real size. Mode 0 feeds the bytes as they are (the
// checksum paths themselves).
#include <algorithm>
#include <cstring>
#include <vector>

#include "formats/archive/archive_format.h"
#include "formats/archive/archive_reader.h"
#include "formats/archive/checksum.h"
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "formats/archive/volume_view.h"
#include "tests/fuzz/fuzz_support.h"

using namespace sokudo;

namespace {

bool in_file(uint64_t offset, uint64_t size, size_t limit) { return offset <= limit && size <= limit - offset; }

void repair_checksums(std::vector<unsigned char>& f, bool fix_size) {
  if (f.size() < sizeof(sok::FileHeader)) return;
  sok::FileHeader h;
  std::memcpy(&h, f.data(), sizeof h);
  if (fix_size) h.file_size = f.size();
  const uint64_t obj_bytes = uint64_t(h.object_count) * sizeof(sok::ObjectRecord);
  const uint64_t sec_bytes = uint64_t(h.section_count) * sizeof(sok::SectionRecord);
  if (h.object_count < (1u << 16) && h.section_count < (1u << 16) &&
      in_file(h.toc_offset, obj_bytes + sec_bytes, f.size())) {
    unsigned char* secs = f.data() + h.toc_offset + obj_bytes;
    for (uint32_t i = 0; i < h.section_count; ++i) {
      sok::SectionRecord s;
      std::memcpy(&s, secs + i * sizeof s, sizeof s);
      if (!in_file(s.offset, s.size, f.size())) continue;
      // Brick directories and mesh page tables both start each record with offset, checksum and
      // stored_size of a payload (formats/archive/archive_format.h, formats/archive/mesh_format.h).
      if ((s.type == uint32_t(sok::SectionType::kBrickDirectory) || s.type == 17) && s.stride >= 20) {
        for (uint64_t r = 0; r + s.stride <= s.size && r < (1u << 20); r += s.stride) {
          unsigned char* rec = f.data() + s.offset + r;
          uint64_t off;
          uint32_t stored;
          std::memcpy(&off, rec, 8);
          std::memcpy(&stored, rec + 16, 4);
          if (in_file(off, stored, f.size())) {
            const uint64_t c = checksum64(f.data() + off, stored);
            std::memcpy(rec + 8, &c, 8);
          }
        }
      }
      s.checksum = checksum64(f.data() + s.offset, size_t(s.size));
      std::memcpy(secs + i * sizeof s, &s, sizeof s);
    }
    h.toc_size = obj_bytes + sec_bytes;
    h.toc_checksum = checksum64(f.data() + h.toc_offset, size_t(h.toc_size));
  }
  h.header_checksum = 0;
  h.header_checksum = checksum64(&h, sizeof h);
  std::memcpy(f.data(), &h, sizeof h);
}

void exercise_volume(const VolumeView& v) {
  static std::vector<unsigned char> brick;
  brick.resize(v.brick_bytes());
  int decodes = 0;
  for (uint32_t t = 0; t < v.timesteps() && decodes < 16; ++t)
    for (uint32_t l = 0; l < v.levels() && decodes < 16; ++l) {
      const auto entries = v.bricks(t, l);
      for (uint64_t i = 0; i < entries.size() && decodes < 16; ++i, ++decodes) {
        (void)v.decode_brick(t, l, i, brick.data(), (decodes & 1) == 0);
      }
    }
  // A small region at the far corner of level 0 (crosses brick borders when dims allow).
  const auto& L = v.level(0, 0);
  uint64_t lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    hi[a] = L.dims[a];
    lo[a] = hi[a] > 3 ? hi[a] - 3 : 0;
  }
  std::vector<unsigned char> region(27 * 8);
  (void)v.read_region(0, 0, lo, hi, region.data());
}

// What MeshView::open and decode_page accept must be safe to draw: every meshlet inside its
// page's vertices and triangles, every local index inside its meshlet.
void exercise_mesh(const MeshView& m) {
  static DecodedPage page;
  const auto pages = m.pages();
  const auto meshlets = m.meshlets();
  for (uint32_t p = 0; p < pages.size() && p < 8; ++p) {
    if (!m.decode_page(p, page, (p & 1) == 0).is_ok()) continue;
    const auto& rec = pages[p];
    for (uint64_t i = rec.first_meshlet; i < uint64_t(rec.first_meshlet) + rec.meshlet_count; ++i) {
      const auto& ml = meshlets[i];
      if (uint64_t(ml.vertex_offset) + ml.vertex_count > rec.vertex_count) __builtin_trap();
      if (uint64_t(ml.triangle_offset) + ml.triangle_count > rec.triangle_count) __builtin_trap();
      const uint8_t* idx = page.indices() + size_t(ml.triangle_offset) * 3;
      for (uint32_t k = 0; k < uint32_t(ml.triangle_count) * 3; ++k) {
        if (idx[k] >= ml.vertex_count) __builtin_trap();
      }
      float v[3];
      page.position(ml.vertex_offset + ml.vertex_count - 1, v);
      page.normal(ml.vertex_offset, v);
    }
  }
  for (uint32_t part = 0; part < m.parts().size() && part < 4; ++part) (void)m.part_name(part);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1 || size > (8u << 20)) return 0;
  const uint8_t mode = data[0];
  std::vector<unsigned char> file(data + 1, data + size);
  if (mode & 1) repair_checksums(file, (mode & 2) != 0);
  const std::string path = fuzz::write_scratch(file.data(), file.size(), ".sok");
  auto a = Archive::open(path);
  if (!a) return 0;
  const Archive& ar = **a;
  for (size_t o = 0; o < ar.object_count(); ++o) {
    (void)ar.object_name(o);
    if (ar.object(o).kind == uint32_t(sok::ObjectKind::kVolume)) {
      auto v = VolumeView::open(ar, o);
      if (v) exercise_volume(*v);
    } else if (ar.object(o).kind == uint32_t(sok::ObjectKind::kMesh)) {
      auto m = MeshView::open(ar, o);
      if (m) exercise_mesh(*m);
    }
  }
  (void)ar.default_object(0, "");
  return 0;
}
