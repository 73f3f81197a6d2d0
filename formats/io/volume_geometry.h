// A volume's physical geometry as the readers find it and the user overrides it: voxel spacing,
// the position of voxel (0,0,0)'s corner, and the spatial unit.
//
// Every reader fills VolumeInfo::spacing / origin / units from its file's own metadata (and says
// where it found them in VolumeInfo::geometry_from). open_volume() then checks what the file said
// (a zero, negative or non-finite spacing becomes 1, with a warning naming the file and the field)
// and applies the user's --spacing / --origin / --units, which win over the file.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>

#include "formats/archive/status.h"

namespace sokudo {

class VolumeReader;
struct VolumeInfo;

struct GeometryOverride {
  std::optional<std::array<double, 3>> spacing;  // x, y, z; each > 0 and finite
  std::optional<std::array<double, 3>> origin;   // x, y, z; each finite
  std::string units;                             // a length unit (canonical_length_unit), empty: keep
  bool any() const { return spacing || origin || !units.empty(); }
};

// A length unit in its canonical spelling ("m", "mm", "um", "nm") and the factor that turns a value
// in the given unit into the canonical one ("cm" -> "mm" x 10, "micron" -> "um" x 1, "Å" -> "nm" x
// 0.1, "inch" -> "mm" x 25.4). Empty when the unit is not a length unit sokudo knows ("pixel", "").
struct LengthUnit {
  std::string name;
  double factor = 1;
};
std::optional<LengthUnit> canonical_length_unit(const std::string& unit);

// Parses "X,Y,Z" for `flag`; positive: every value > 0 (a spacing), else only finite (an origin).
Result<std::array<double, 3>> parse_triple(const std::string& text, const char* flag, bool positive);

// Replaces every zero, negative or non-finite spacing and every non-finite origin the reader found
// by 1 (spacing) or 0 (origin), and drops a singular or non-finite voxel-to-world map (axis-aligned
// instead), adding a warning to info.warnings that names `file` and the field.
void keep_valid_geometry(VolumeInfo& info, const std::string& file);

// Wraps `reader` so that its info() is `base` (the reader's info after keep_valid_geometry) with
// the override applied; what the file said is kept in geometry_from ("given on the command line
// (the file: spacing 1 x 1 x 1 ...)").
std::unique_ptr<VolumeReader> with_geometry(std::unique_ptr<VolumeReader> reader, const GeometryOverride& g,
                                            VolumeInfo base);

// "0.957 x 0.957 x 1.5 mm" for summaries.
std::string describe_spacing(const std::array<double, 3>& spacing, const std::string& units);

}  // namespace sokudo
