// The voxel geometry an HDF5 volume file carries, from the first of these conventions present:
//   1. MINC2: /minc-2.0/dimensions/{x,y,z}space attributes `step`, `start`, `units` and
//      `direction_cosines` (a negative step or a rotation kept as the voxel-to-world map);
//   2. the dataset's `element_size_um` attribute (z, y, x in micrometres: the ImageJ/Fiji HDF5 and
//      ilastik convention);
//   3. NeXus NXdata: the dataset's group (NX_class "NXdata") names coordinate datasets in its
//      `axes` attribute (slowest first, "." for none, or the older "z:y:x"); each holds the voxel
//      centres or the bin edges, uniform (a non-uniform one gives its mean step and a warning),
//      descending ones kept as flips, unit from their `units` attribute;
//   4. DXchange (APS tomography; the paths tomopy-cli and tomocupy read, in their order):
//      /measurement/instrument/detection_system/objective/resolution (effective pixel size), else
//      /measurement/instrument/detector/actual_pixel_size_x (and _y), else
//      /measurement/instrument/detector/pixel_size_x (and _y) divided by
//      /measurement/instrument/detection_system/objective/magnification when present. The value's
//      `units` attribute names the unit, micrometres when absent (the DXchange default). A
//      reconstructed slice has the pixel size, so z takes x's.
#pragma once

#include <hdf5.h>

#include <array>
#include <string>
#include <vector>

namespace sokudo {

struct Hdf5Geometry {
  std::array<double, 3> spacing{1, 1, 1};  // x, y, z
  std::array<double, 3> origin{0, 0, 0};   // voxel (0,0,0)'s corner
  std::array<double, 9> axes{};            // VolumeInfo::axes (MINC2 flips and rotations); zero: aligned
  std::string units;                       // canonical (canonical_length_unit), empty if unknown
  std::string from;                        // the convention and path read; empty: none found
  std::vector<std::string> warnings;       // "field: why it was not used"
};

Hdf5Geometry read_hdf5_geometry(hid_t file, hid_t dataset, const std::string& dataset_path);

}  // namespace sokudo
