#include "formats/io/ome_ngff.h"

#include <utility>

namespace sokudo {

namespace {

// sokudo's spatial units and their UDUNITS-2 names, both ways.
constexpr std::pair<const char*, const char*> kUnits[] = {
    {"mm", "millimeter"}, {"um", "micrometer"}, {"nm", "nanometer"}, {"m", "meter"}};

}  // namespace

std::string ome_space_unit(const std::string& u) {
  for (const auto& [short_name, ome_name] : kUnits)
    if (u == short_name) return ome_name;
  return "";
}

nlohmann::json ome_multiscales(const OmeMultiscale& m, const std::string& version) {
  nlohmann::json axes = nlohmann::json::array();
  for (const auto& a : m.axes) {
    nlohmann::json j = {{"name", a.name}, {"type", a.type}};
    if (!a.unit.empty()) j["unit"] = a.unit;
    axes.push_back(j);
  }
  nlohmann::json datasets = nlohmann::json::array();
  for (const auto& d : m.datasets)
    datasets.push_back(
        {{"path", d.path},
         {"coordinateTransformations",
          {{{"type", "scale"}, {"scale", d.scale}}, {{"type", "translation"}, {"translation", d.translation}}}}});
  nlohmann::json ms = {{"name", m.name}, {"axes", axes}, {"datasets", datasets}};
  if (!m.type.empty()) ms["type"] = m.type;
  if (version == "0.4") ms["version"] = "0.4";
  return nlohmann::json::array({ms});
}

nlohmann::json ome_v05_attributes(const OmeMultiscale& m) {
  return {{"ome", {{"version", "0.5"}, {"multiscales", ome_multiscales(m, "0.5")}}}};
}

}  // namespace sokudo

namespace sokudo {

namespace {

Status ome_error(const std::string& what, const std::string& msg) {
  return error(ErrorCode::kFormat, what + ": OME-NGFF multiscales: " + msg);
}

// Applies a coordinateTransformations list (scale then translation) to scale / translation.
Status apply_transforms(const nlohmann::json& list, size_t n, std::vector<double>& scale,
                        std::vector<double>& translation, const std::string& what) {
  if (list.is_null()) return Status::ok();
  if (!list.is_array()) return ome_error(what, "coordinateTransformations is not a list");
  for (const auto& t : list) {
    const std::string type = t.value("type", "");
    if (type == "identity") continue;
    if (type != "scale" && type != "translation")
      return error(ErrorCode::kUnsupported, what + ": coordinate transformation '" + type + "'");
    const auto& v = t.contains(type) ? t[type] : nlohmann::json();
    if (!v.is_array() || v.size() != n) return ome_error(what, type + " must list one number per axis");
    for (size_t i = 0; i < n; ++i) {
      if (!v[i].is_number()) return ome_error(what, type + " holds " + v[i].dump());
      const double x = v[i].get<double>();
      if (type == "scale") {
        scale[i] *= x;
        translation[i] *= x;
      } else {
        translation[i] += x;
      }
    }
  }
  return Status::ok();
}

}  // namespace

std::string short_space_unit(const std::string& u) {
  for (const auto& [short_name, ome_name] : kUnits)
    if (u == ome_name) return short_name;
  return "";
}

static Result<OmeMultiscale> parse_ome_multiscales_unchecked(const nlohmann::json& attrs, std::string& version,
                                                             const std::string& what) {
  const bool v05 = attrs.contains("ome") && attrs["ome"].is_object();
  const auto& holder = v05 ? attrs["ome"] : attrs;
  if (!holder.contains("multiscales") || !holder["multiscales"].is_array() || holder["multiscales"].empty())
    return error(ErrorCode::kNotFound, what + ": not an OME-Zarr image (no multiscales in the group's attributes)");
  const auto& ms = holder["multiscales"][0];
  version = v05 ? holder.value("version", "0.5") : ms.value("version", "0.4");
  OmeMultiscale m;
  m.name = ms.value("name", "");
  m.type = ms.value("type", "");
  if (!ms.contains("axes") || !ms["axes"].is_array()) return ome_error(what, "no axes");
  for (const auto& a : ms["axes"]) {
    if (a.is_string())
      m.axes.push_back({a.get<std::string>(), "", ""});  // v0.3: names only
    else
      m.axes.push_back({a.value("name", ""), a.value("type", ""), a.value("unit", "")});
  }
  const size_t n = m.axes.size();
  if (!ms.contains("datasets") || !ms["datasets"].is_array() || ms["datasets"].empty())
    return ome_error(what, "no datasets");
  for (const auto& d : ms["datasets"]) {
    OmeDataset ds{d.value("path", ""), std::vector<double>(n, 1.0), std::vector<double>(n, 0.0)};
    if (ds.path.empty()) return ome_error(what, "a dataset without a path");
    if (auto s =
            apply_transforms(d.value("coordinateTransformations", nlohmann::json()), n, ds.scale, ds.translation, what);
        !s)
      return s;
    if (auto s = apply_transforms(ms.value("coordinateTransformations", nlohmann::json()), n, ds.scale, ds.translation,
                                  what);
        !s)
      return s;
    m.datasets.push_back(std::move(ds));
  }
  return m;
}

Result<OmeMultiscale> parse_ome_multiscales(const nlohmann::json& attributes, std::string& version,
                                            const std::string& what) {
  try {
    return parse_ome_multiscales_unchecked(attributes, version, what);
  } catch (const nlohmann::json::exception& e) {
    return ome_error(what, std::string("malformed (") + e.what() + ")");
  }
}

}  // namespace sokudo
