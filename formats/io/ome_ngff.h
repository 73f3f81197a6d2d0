// OME-NGFF multiscale image metadata: the `multiscales` list of an OME-Zarr image group,
// v0.4 (Zarr v2, in `.zattrs`) and v0.5 (Zarr v3, under `attributes.ome` of the group's
// zarr.json). Each dataset (level) carries a scale and a translation; the transform maps an
// array index to the physical position of that voxel's centre (OME-NGFF's convention).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formats/archive/status.h"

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

namespace sokudo {

// Reads the first image of an OME-Zarr group's attributes: v0.5 (`ome.multiscales`) or v0.4
// and earlier (`multiscales`). Each dataset's scale and translation are composed with the
// multiscale's own coordinateTransformations; missing ones are 1 and 0. version is set to the
// version found. `what` names the group in errors (kFormat; kNotFound when there are none).
Result<OmeMultiscale> parse_ome_multiscales(const nlohmann::json& attributes, std::string& version,
                                            const std::string& what);

// "millimeter" -> "mm", "micrometer" -> "um", "nanometer" -> "nm", "meter" -> "m"; else "".
std::string short_space_unit(const std::string& ome_unit);

}  // namespace sokudo
