// sokudo export: a volume of a .sok archive as an OME-Zarr image, without re-encoding what need
// not be. Zarr v3 / OME-NGFF 0.5 (default): one sharded array per LOD level, inner chunks =
// bricks (32 x 32 x 64, z y x), a brick's zstd payload copied into its shard as is. Zarr v2 /
// OME-NGFF 0.4: one chunk file per brick. Empty bricks are missing chunks (they read as the
// fill value, exactly what `sokudo extract` gives for them). The export is built under a
// temporary name beside the destination and renamed onto it complete, or not at all.
//
// Plan (dtype, fill value, array specs, multiscales): tools/zarr_export_plan.h. One brick's chunk
// bytes: tools/zarr_brick_chunks.h. The Zarr and OME-NGFF metadata: formats/io/.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "formats/archive/status.h"

namespace sokudo {

struct ZarrExportOptions {
  std::string archive, output, object;
  int zarr_format = 3;
  std::array<uint64_t, 3> shard{0, 0, 0};  // z, y, x voxels (multiples of 32, 32, 64); 0: default 256x256x512
  int zstd_level = 3;                      // for chunks that must be (re-)encoded
  bool force = false;                      // replace an existing destination
  // Pack chunks tightly in shards. Default: copied payloads start on 4 KiB as in the archive
  // (the same disk blocks, copied page by page in the kernel, several times faster).
  bool pack = false;
  // Check every copied payload's XXH3 checksum first (a damaged archive is refused, exit 3). Off:
  // the bytes are copied unread, as cp would (for an archive `sokudo verify` has just checked).
  bool verify = true;
  bool bdv_xml = true;  // write the BigDataViewer sidecar (<output stem>.xml)
};

struct ZarrExportSummary {
  std::string object;
  std::string dtype;  // the arrays' data type
  uint32_t levels = 0, timesteps = 0;
  uint64_t chunks_copied = 0;   // brick payloads copied as they are
  uint64_t chunks_encoded = 0;  // chunks zstd-encoded here (raw or constant bricks, converted types)
  uint64_t chunks_missing = 0;  // empty (fill-value) bricks: no bytes written
  uint64_t files = 0, bytes = 0;
  std::string bdv_xml;             // the sidecar written, if any
  std::vector<std::string> notes;  // what a reader should know: value scaling, empty culling, geometry
  double seconds = 0;
};

Result<ZarrExportSummary> export_zarr(const ZarrExportOptions& options);

}  // namespace sokudo
