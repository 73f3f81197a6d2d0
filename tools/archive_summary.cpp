#include "tools/archive_summary.h"
#include "formats/archive/volume_view.h"
#include "tools/payload_sharing.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace sokudo {

namespace {
nlohmann::ordered_json num(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}
}  // namespace

Result<nlohmann::ordered_json> summarize_volume(const Archive& a, size_t object) {
  auto v = VolumeView::open(a, object);
  if (!v) return v.status();
  const auto& p = v->params();
  nlohmann::ordered_json o;
  o["name"] = a.object_name(object);
  o["kind"] = "volume";
  o["dims"] = {p.dims[0], p.dims[1], p.dims[2]};
  o["timesteps"] = p.timesteps;
  o["spacing"] = {p.spacing[0], p.spacing[1], p.spacing[2]};
  o["origin"] = {p.origin[0], p.origin[1], p.origin[2]};
  o["units"] = std::string(p.units, strnlen(p.units, sizeof p.units));
  if (sok::has_axes(p))
    o["axes"] = {
        {p.axes[0], p.axes[1], p.axes[2]}, {p.axes[3], p.axes[4], p.axes[5]}, {p.axes[6], p.axes[7], p.axes[8]}};
  o["time_step"] = p.time_step;
  o["brick"] = {p.brick[0], p.brick[1], p.brick[2]};
  o["levels"] = p.levels;
  o["source_dtype"] = dtype_name(DType(p.source_dtype));
  o["stored_dtype"] = dtype_name(DType(p.stored_dtype));
  o["scale"] = p.scale;
  o["offset"] = p.offset;
  o["value_range"] = {num(p.value_min), num(p.value_max)};
  o["error_bound"] = p.error_bound;
  o["lod_filter"] = p.lod_filter == uint8_t(sok::LodFilter::kMax) ? "max" : "mean";
  if (p.empty_rule == uint8_t(sok::EmptyRule::kBand)) {
    o["empty_band"] = {num(p.empty_lo), num(p.empty_hi)};
    o["empty_fill"] = p.empty_fill;
  } else {
    o["empty_band"] = nullptr;
  }
  o["nonfinite"] = p.nonfinite_count;
  o["clamped"] = p.clamped_count;
  uint64_t total = 0, empty = 0, constant = 0, stored = 0, bytes = 0, dir_bytes = 0, paged_levels = 0;
  nlohmann::ordered_json levels = nlohmann::ordered_json::array();
  for (uint32_t l = 0; l < p.levels; ++l) {
    uint64_t lt = 0, le = 0, lc = 0, ls = 0, lb = 0;
    for (uint32_t t = 0; t < p.timesteps; ++t) {
      const auto& L = v->level(t, l);
      lt += L.brick_count;
      le += L.empty_count;
      lc += L.constant_count;
      ls += L.stored_count;
      lb += L.stored_bytes;
    }
    if (l == 0) {
      total = lt;
      empty = le;
      constant = lc;
      stored = ls;
    }
    bytes += lb;
    const auto& L0 = v->level(0, l);
    uint64_t pages = 0, stored_pages = 0, paged = 0;
    for (uint32_t t = 0; t < p.timesteps; ++t) {
      const auto& L = v->level(t, l);
      const BrickDirectory d = v->bricks(t, l);
      paged += d.is_paged();
      pages += d.page_table().size();
      stored_pages += d.stored_pages();
      dir_bytes +=
          a.sections()[L.directory_section].size + (d.is_paged() ? a.sections()[L.directory_section + 1].size : 0);
    }
    paged_levels += paged;
    levels.push_back(
        {{"level", l},
         {"dims", {L0.dims[0], L0.dims[1], L0.dims[2]}},
         {"grid", {L0.grid[0], L0.grid[1], L0.grid[2]}},
         {"bricks", {{"total", lt}, {"empty", le}, {"constant", lc}, {"stored", ls}}},
         {"bytes_stored", lb},
         {"directory",
          paged ? nlohmann::ordered_json{{"layout", "paged"}, {"pages", pages}, {"pages_stored", stored_pages}}
                : nlohmann::ordered_json{{"layout", "dense"}}}});
  }
  o["directory"] = {{"paged_levels", paged_levels}, {"bytes", dir_bytes}};
  o["bricks"] = {{"total", total}, {"empty", empty}, {"constant", constant}, {"stored", stored}};
  o["bytes_stored"] = bytes;
  if (p.timesteps > 1) {
    const SharedPayloads shared =
        count_shared(p.timesteps, p.levels, [&](uint32_t t, uint32_t l) { return v->bricks(t, l); });
    o["shared_payloads"] = {{"bricks", shared.bricks}, {"bytes_saved", shared.bytes}};
  }
  o["per_level"] = levels;
  return o;
}

Result<nlohmann::ordered_json> summarize_archive(const Archive& a) {
  nlohmann::ordered_json j;
  j["path"] = a.path();
  j["format_version"] = a.format_version();
  j["file_size"] = a.file_size();
  j["objects"] = nlohmann::ordered_json::array();
  for (size_t i = 0; i < a.object_count(); ++i) {
    const auto kind = a.object(i).kind;
    Result<nlohmann::ordered_json> o =
        kind == uint32_t(sok::ObjectKind::kVolume) ? summarize_volume(a, i)
        : kind == uint32_t(sok::ObjectKind::kMesh)
            ? summarize_mesh(a, i)
            : Result<nlohmann::ordered_json>(
                  error(ErrorCode::kUnsupported,
                        a.where("object '" + a.object_name(i) + "' has unknown kind " + std::to_string(kind))));
    if (!o) return o.status();
    j["objects"].push_back(std::move(*o));
  }
  return j;
}

std::string describe_archive(const nlohmann::ordered_json& j) {
  std::ostringstream s;
  s << j["path"].get<std::string>() << ": sokudo archive " << j["format_version"].get<std::string>() << ", "
    << j["file_size"].get<uint64_t>() << " bytes, " << j["objects"].size() << " object(s)\n";
  for (const auto& o : j["objects"]) {
    s << "  " << o["kind"].get<std::string>() << " '" << o["name"].get<std::string>() << "'\n";
    for (const auto& [k, v] : o.items()) {
      if (k == "name" || k == "kind" || k == "per_level") continue;
      s << "    " << k << ": " << v.dump() << "\n";
    }
  }
  return s.str();
}

}  // namespace sokudo
