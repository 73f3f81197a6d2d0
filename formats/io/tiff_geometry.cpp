#include "formats/io/tiff_geometry.h"

#include <cmath>
#include <cstdlib>

#include "formats/io/volume_geometry.h"

namespace sokudo {

std::map<std::string, std::string> imagej_entries(const std::string& d) {
  std::map<std::string, std::string> kv;
  if (d.rfind("ImageJ=", 0) != 0) return kv;
  size_t pos = 0;
  while (pos < d.size()) {
    size_t end = d.find('\n', pos);
    if (end == std::string::npos) end = d.size();
    const std::string line = d.substr(pos, end - pos);
    const size_t eq = line.find('=');
    if (eq != std::string::npos) kv[line.substr(0, eq)] = line.substr(eq + 1);
    pos = end + 1;
  }
  return kv;
}

namespace {

// 1 / resolution, or 0 when the tag is absent or not a positive finite number.
double pixel_size(TIFF* tif, ttag_t tag) {
  float res = 0;
  if (!TIFFGetField(tif, tag, &res) || !std::isfinite(res) || !(res > 0)) return 0;
  return 1.0 / double(res);
}

void apply_unit(TiffGeometry& g, const std::string& unit, const std::string& field) {
  auto lu = canonical_length_unit(unit);
  if (!lu) {
    if (!unit.empty() && unit != "pixel" && unit != "pixels")
      g.warnings.push_back(field + ": unit '" + unit + "' is not a length unit sokudo knows; kept unitless");
    return;
  }
  g.units = lu->name;
  for (double& s : g.spacing) s *= lu->factor;
}

}  // namespace

TiffGeometry read_tiff_geometry(TIFF* tif) {
  TiffGeometry g;
  char* desc = nullptr;
  const auto ij = TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &desc) && desc ? imagej_entries(desc)
                                                                             : std::map<std::string, std::string>{};
  const double x = pixel_size(tif, TIFFTAG_XRESOLUTION), y = pixel_size(tif, TIFFTAG_YRESOLUTION);
  if (!ij.empty()) {
    g.spacing = {x > 0 ? x : 1, y > 0 ? y : (x > 0 ? x : 1), 1};
    if (auto it = ij.find("spacing"); it != ij.end()) {
      char* end = nullptr;
      const double z = std::strtod(it->second.c_str(), &end);
      g.spacing[2] = z;  // keep_valid_geometry names a bad value
      if (end == it->second.c_str()) g.warnings.push_back("ImageJ spacing '" + it->second + "' is not a number");
    }
    g.from = "ImageJ XResolution/YResolution, spacing, unit";
    const auto u = ij.find("unit");
    apply_unit(g, u == ij.end() ? "" : u->second, "ImageJ unit");
    return g;
  }
  if (x <= 0) return g;
  uint16_t ru = RESUNIT_INCH;
  TIFFGetFieldDefaulted(tif, TIFFTAG_RESOLUTIONUNIT, &ru);
  g.spacing = {x, y > 0 ? y : x, x};
  g.from = "TIFF XResolution/YResolution (z taken as x)";
  if (ru == RESUNIT_INCH) apply_unit(g, "inch", "ResolutionUnit");
  if (ru == RESUNIT_CENTIMETER) apply_unit(g, "cm", "ResolutionUnit");
  return g;
}

}  // namespace sokudo
