// Mesh objects in `sokudo info`: the counts, meshlet averages, bounds and position error.
#include "formats/archive/mesh_format.h"
#include "formats/archive/mesh_view.h"
#include "tools/archive_summary.h"

namespace sokudo {

Result<nlohmann::ordered_json> summarize_mesh(const Archive& a, size_t object) {
  auto v = MeshView::open(a, object);
  if (!v) return v.status();
  const auto& p = v->params();
  nlohmann::ordered_json o;
  o["name"] = a.object_name(object);
  o["kind"] = "mesh";
  o["parts"] = p.part_count;
  o["vertices"] = p.vertex_count;
  o["triangles"] = p.triangle_count;
  o["meshlets"] = p.meshlet_count;
  o["pages"] = p.page_count;
  o["avg_vertices_per_meshlet"] = p.meshlet_count ? double(p.meshlet_vertex_count) / double(p.meshlet_count) : 0.0;
  o["avg_triangles_per_meshlet"] = p.meshlet_count ? double(p.triangle_count) / double(p.meshlet_count) : 0.0;
  o["mean_sphere_radius"] = p.mean_sphere_radius;
  o["position_error_bound"] = p.position_error_bound;
  o["bounds"] = {{p.bounds_min[0], p.bounds_min[1], p.bounds_min[2]},
                 {p.bounds_max[0], p.bounds_max[1], p.bounds_max[2]}};
  o["max_vertices"] = p.max_vertices;
  o["max_triangles"] = p.max_triangles;
  o["positions"] = p.position_format == uint8_t(sok::PositionFormat::kQ16) ? "q16" : "f32";
  o["normals"] = p.normal_format == uint8_t(sok::NormalFormat::kOct16) ? "oct16" : "f32";
  o["normal_source"] = p.normal_source == uint8_t(sok::NormalSource::kFile)           ? "file"
                       : p.normal_source == uint8_t(sok::NormalSource::kAreaWeighted) ? "area_weighted"
                                                                                      : "mixed";
  o["crease_angle"] = p.crease_angle;
  o["split_vertices"] = p.split_vertex_count;
  o["degenerate_dropped"] = p.degenerate_count;
  o["welded"] = p.welded_count;
  o["weld_tolerance"] = p.weld_tolerance;
  uint64_t stored = 0;
  for (const auto& pg : v->pages()) stored += pg.stored_size;
  o["bytes_stored"] = stored;
  nlohmann::ordered_json names = nlohmann::ordered_json::array();
  for (uint32_t i = 0; i < p.part_count; ++i) {
    const auto& pr = v->parts()[i];
    names.push_back({{"name", v->part_name(i)},
                     {"triangles", pr.triangle_count},
                     {"vertices", pr.vertex_count},
                     {"meshlets", pr.meshlet_count},
                     {"pages", pr.page_count}});
  }
  o["part_list"] = names;
  return o;
}

}  // namespace sokudo
