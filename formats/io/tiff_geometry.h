// The voxel geometry a TIFF (the first page of a stack, or the first file) carries:
//   - an ImageJ hyperstack (ImageDescription starting "ImageJ="): x and y from 1 / XResolution and
//     1 / YResolution in the description's `unit`, z from its `spacing` (1 when absent, as ImageJ
//     reads it);
//   - any other TIFF: x and y from 1 / XResolution, 1 / YResolution with ResolutionUnit (inch or
//     cm, stored in mm); z is taken equal to x, since a plain TIFF says nothing about z.
// No resolution tags, or ResolutionUnit "none" outside ImageJ: spacing 1, no unit.
#pragma once

#include <tiffio.h>

#include <array>
#include <map>
#include <string>
#include <vector>

namespace sokudo {

struct TiffGeometry {
  std::array<double, 3> spacing{1, 1, 1};
  std::string units;  // canonical, empty when unknown
  std::string from;   // tags read; empty: none
  std::vector<std::string> warnings;
};

TiffGeometry read_tiff_geometry(TIFF* tif);

// ImageDescription "key=value" lines of an ImageJ file; empty when it is not one.
std::map<std::string, std::string> imagej_entries(const std::string& description);

}  // namespace sokudo
