// The BigDataViewer sidecar of an OME-Zarr export: a SpimData 0.2 XML whose ImageLoader is
// `bdv.ome.zarr` (MoBIE's mobie-io loader for OME-Zarr v0.4 on Zarr v2), so BigDataViewer,
// MoBIE and BigStitcher-based tools open the export with its voxel size and placement. Those
// loaders read Zarr v2 only: for a v3 export no sidecar is written and a note says so.
#pragma once

#include <string>
#include <vector>

#include "tools/zarr_export_plan.h"

namespace sokudo {

// "<stem>.xml" beside the export ("head.ome.zarr" -> "head.xml").
std::string bdv_sidecar_path(const std::string& export_path);

// Writes the sidecar (atomically) and returns its path; for zarr_format 3 writes nothing,
// returns "" and adds a note.
Result<std::string> write_bdv_sidecar(const VolumeView& v, const ZarrExportPlan& plan, const std::string& export_path,
                                      int zarr_format, std::vector<std::string>& notes);

}  // namespace sokudo
