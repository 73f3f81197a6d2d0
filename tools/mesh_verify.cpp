// Mesh objects in `sokudo verify`: the tables (MeshView::open checks strides, counts, ranges and
// limits), then every page decoded with its checksum and every local index checked, every
// meshlet sphere checked against its decoded vertices; every page's payload range goes to the
// archive-wide overlap check (tools/archive_verify.cpp).
#include <cmath>

#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "tools/archive_verify.h"

namespace sokudo {

void verify_mesh_object(const Archive& a, size_t object, VerifyReport& rep, std::vector<PayloadSpan>& spans) {
  auto v = MeshView::open(a, object);
  if (!v) {
    rep.problems.push_back(v.status().message());
    return;
  }
  DecodedPage page;
  const std::string name = "mesh '" + a.object_name(object) + "'";
  for (uint32_t g = 0; g < v->pages().size(); ++g) {
    const auto& pg = v->pages()[g];
    spans.push_back({pg.offset, pg.offset + pg.stored_size, name + " page " + std::to_string(g)});
    Status s = v->decode_page(g, page, true);
    if (!s.is_ok()) {
      rep.problems.push_back(s.message());
      continue;
    }
    rep.payload_bytes += pg.stored_size;
    ++rep.bricks_checked;
    for (uint32_t m = pg.first_meshlet; m < pg.first_meshlet + pg.meshlet_count; ++m) {
      const auto& ml = v->meshlets()[m];
      for (uint32_t i = 0; i < ml.vertex_count; ++i) {
        float p[3];
        page.position(ml.vertex_offset + i, p);
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += (double(p[k]) - ml.center[k]) * (double(p[k]) - ml.center[k]);
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) || std::sqrt(d2) > double(ml.radius)) {
          rep.problems.push_back(a.where(name + " meshlet " + std::to_string(m) + ": vertex " + std::to_string(i) +
                                         " lies outside its bounding sphere or is not finite"));
          break;
        }
      }
    }
  }
}

}  // namespace sokudo
