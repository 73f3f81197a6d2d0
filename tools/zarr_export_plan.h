// What an OME-Zarr export of one volume object looks like, decided before a byte is written:
// the arrays' data type (the stored type; f16 widened to f32, which most viewers can read), the
// fill value (the stored value empty bricks read as), one ZarrArraySpec per level and the
// multiscales metadata (scale and translation per level from the archive's geometry).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "formats/archive/volume_view.h"
#include "formats/io/ome_ngff.h"
#include "formats/io/zarr_array.h"

namespace sokudo {

struct ZarrExportPlan {
  DType dtype = DType::kU8;  // of the arrays
  bool widen_f16 = false;    // stored f16, exported as f32
  uint64_t fill_bits = 0;    // in dtype
  std::vector<ZarrArraySpec> levels;
  OmeMultiscale multiscale;
  nlohmann::json sokudo_attributes;  // value scaling, provenance, the full voxel-to-world map
  std::vector<std::string> notes;
};

// shard: z, y, x voxels (0: default 256 x 256 x 512), clipped to each level's brick grid.
Result<ZarrExportPlan> plan_zarr_export(const VolumeView& v, const std::string& object_name, int zarr_format,
                                        std::array<uint64_t, 3> shard, int zstd_level);

// The export dtype's bit pattern of a stored-type value (f16 -> f32 when widening).
uint64_t export_bits(const ZarrExportPlan& plan, uint64_t stored_bits);

}  // namespace sokudo
