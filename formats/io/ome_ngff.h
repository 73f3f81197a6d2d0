// OME-NGFF multiscale image metadata: the `multiscales` list of an OME-Zarr image group,
// v0.4 (Zarr v2, in `.zattrs`) and v0.5 (Zarr v3, under `attributes.ome` of the group's
// zarr.json). Each dataset (level) carries a scale and a translation; the transform maps an
// array index to the physical position of that voxel's centre (OME-NGFF's convention).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace sokudo {

struct OmeAxis {
  std::string name;  // "t", "z", "y", "x"
  std::string type;  // "time", "space"
  std::string unit;  // UDUNITS-2 name ("millimeter", "second"); empty: not written
};

struct OmeDataset {
  std::string path;                 // the array below the group, "0", "1", ...
  std::vector<double> scale;        // per axis, slowest first
  std::vector<double> translation;  // per axis, slowest first
};

struct OmeMultiscale {
  std::string name;
  std::vector<OmeAxis> axes;
  std::vector<OmeDataset> datasets;  // level 0 first
  std::string type;                  // how the levels were made ("mean", "max"), may be empty
};

// "mm" -> "millimeter", "um" -> "micrometer", "nm" -> "nanometer", "m" -> "meter"; "" and
// anything else: "" (no unit written).
std::string ome_space_unit(const std::string& short_unit);

// The `multiscales` array for one image, in OME-NGFF `version` "0.4" (each entry carries its
// version) or "0.5" (the version lives in the enclosing "ome" object: ome_v05_attributes).
nlohmann::json ome_multiscales(const OmeMultiscale& m, const std::string& version);
// {"ome": {"version": "0.5", "multiscales": [...]}}: a v0.5 image group's attributes.
nlohmann::json ome_v05_attributes(const OmeMultiscale& m);

}  // namespace sokudo
