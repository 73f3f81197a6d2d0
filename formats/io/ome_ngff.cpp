#include "formats/io/ome_ngff.h"

namespace sokudo {

std::string ome_space_unit(const std::string& u) {
  if (u == "mm") return "millimeter";
  if (u == "um") return "micrometer";
  if (u == "nm") return "nanometer";
  if (u == "m") return "meter";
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
