// The BigDataViewer sidecar of an OME-Zarr export: a SpimData 0.2 XML whose ImageLoader is
// `bdv.ome.zarr` (MoBIE's mobie-io loader for OME-Zarr v0.4 on Zarr v2), so BigDataViewer,
// MoBIE and BigStitcher-based tools open the export with its voxel size and placement. Those
// loaders read Zarr v2 only: for a v3 export no sidecar is written and a note says so.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "formats/archive/atomic_file.h"
#include "tools/zarr_export_plan.h"

namespace sokudo {

// "<stem>.xml" beside the export ("head.ome.zarr" -> "head.xml").
std::string bdv_sidecar_path(const std::string& export_path);

// Writes the sidecar under a temporary name beside bdv_sidecar_path(export_path); the caller
// publishes it with the export (TemporaryFile::publish). For zarr_format 3: nothing (null) and
// a note.
Result<std::unique_ptr<TemporaryFile>> prepare_bdv_sidecar(const VolumeView& v, const ZarrExportPlan& plan,
                                                           const std::string& export_path, int zarr_format,
                                                           std::vector<std::string>& notes);

}  // namespace sokudo
